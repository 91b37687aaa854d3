//! `bag`: inspect, print, convert rosbag2 bags and extract expert states from them.

use std::collections::HashMap;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use bags::{Bag, MessageFilter, OpenOptions};
use clap::{Parser, Subcommand, ValueEnum};

#[derive(Parser)]
#[command(
    name = "bag",
    about = "Read, print, convert rosbag2 bags (MCAP, sqlite3) and extract expert states"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum CompressionArg {
    Zstd,
    Lz4,
    None,
}

#[derive(Subcommand)]
enum Command {
    /// Storage, version, duration, message counts and per-topic type, count and QoS.
    Info { path: PathBuf },
    /// Print messages in log-time order, one per line.
    Echo {
        path: PathBuf,
        /// Only these topics (repeatable).
        #[arg(long = "topic")]
        topics: Vec<String>,
        /// One JSON object per line: {"topic", "log_time_ns", "type", "msg"}.
        #[arg(long)]
        json: bool,
        /// Only messages logged at or after this time (ns since epoch).
        #[arg(long)]
        start_ns: Option<u64>,
        /// Only messages logged before this time (ns since epoch).
        #[arg(long)]
        end_ns: Option<u64>,
    },
    /// Extract expert state trajectories as the mapping file describes.
    States {
        path: PathBuf,
        /// Mapping file (TOML or YAML), see bags/README.md.
        #[arg(long)]
        map: PathBuf,
        /// CSV rows (episode, step, state...) instead of JSON lines.
        #[arg(long)]
        csv: bool,
    },
    /// Convert any readable bag into a Jazzy MCAP bag folder (metadata.yaml v9).
    Convert {
        input: PathBuf,
        output: PathBuf,
        #[arg(long, value_enum, default_value = "zstd")]
        compression: CompressionArg,
    },
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_target(false)
        .without_time()
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info { path } => info(&path),
        Command::Echo {
            path,
            topics,
            json,
            start_ns,
            end_ns,
        } => echo(
            &path,
            &MessageFilter {
                topics,
                start_ns,
                end_ns,
            },
            json,
        ),
        Command::States { path, map, csv } => states(&path, &map, csv),
        Command::Convert {
            input,
            output,
            compression,
        } => convert(&input, &output, compression),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) {
                return ExitCode::SUCCESS;
            }
            // Every error of the crate already carries its causes in its message.
            let line = format!("{e}").replace('\n', " ");
            eprintln!("bag: error: {line}");
            ExitCode::FAILURE
        }
    }
}

fn open_lenient(path: &PathBuf) -> Result<Bag> {
    Ok(Bag::open_with(
        path,
        &OpenOptions {
            keep_readable_prefix: true,
        },
    )?)
}

/// After printing what was readable, a damaged bag still fails the command.
fn check_damage(bag: &Bag) -> Result<()> {
    match bag.damage().first() {
        Some(d) if bag.damage().len() == 1 => {
            Err(anyhow::anyhow!("{d} (the readable part was printed)"))
        }
        Some(d) => Err(anyhow::anyhow!(
            "{d} (and {} more problems; the readable part was printed)",
            bag.damage().len() - 1
        )),
        None => Ok(()),
    }
}

fn format_duration(ns: u64) -> String {
    format!("{}.{:09}s", ns / 1_000_000_000, ns % 1_000_000_000)
}

/// `YYYY-MM-DD HH:MM:SS.nnnnnnnnn UTC` without a date library (civil-from-days).
fn format_time(ns: u64) -> String {
    let secs = ns / 1_000_000_000;
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}:{:02}.{:09} UTC ({}.{:09})",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60,
        ns % 1_000_000_000,
        secs,
        ns % 1_000_000_000
    )
}

fn info(path: &PathBuf) -> Result<()> {
    let bag = open_lenient(path)?;
    let size: u64 = bag
        .files()
        .iter()
        .filter_map(|f| std::fs::metadata(f).ok())
        .map(|m| m.len())
        .sum();
    let files: Vec<String> = bag
        .files()
        .iter()
        .map(|f| {
            f.file_name().map_or_else(
                || f.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            )
        })
        .collect();
    let version = match bag.metadata() {
        Some(m) if m.version == 0 => "none (metadata.yaml without a version key)".to_string(),
        Some(m) => m.version.to_string(),
        None => "none (no metadata.yaml)".to_string(),
    };
    let mut out = BufWriter::new(std::io::stdout().lock());
    writeln!(out, "Files:             {}", files.join(", "))?;
    writeln!(out, "Bag size:          {size} B")?;
    writeln!(out, "Storage id:        {}", bag.storage().identifier())?;
    writeln!(out, "Version:           {version}")?;
    if let Some(distro) = bag
        .metadata()
        .map(|m| m.ros_distro.as_str())
        .filter(|d| !d.is_empty())
    {
        writeln!(out, "ROS distro:        {distro}")?;
    }
    writeln!(
        out,
        "Duration:          {}",
        format_duration(bag.end_time_ns() - bag.start_time_ns())
    )?;
    writeln!(
        out,
        "Start:             {}",
        format_time(bag.start_time_ns())
    )?;
    writeln!(out, "End:               {}", format_time(bag.end_time_ns()))?;
    writeln!(out, "Messages:          {}", bag.message_count())?;
    writeln!(out, "Topic information:")?;
    for t in bag.topics() {
        let qos = if t.qos.is_empty() {
            "unknown".to_string()
        } else {
            t.qos
                .iter()
                .map(|q| q.summary())
                .collect::<Vec<_>>()
                .join(", ")
        };
        writeln!(
            out,
            "  Topic: {} | Type: {} | Count: {} | Serialization Format: {} | QoS: {}",
            t.name, t.type_name, t.message_count, t.serialization_format, qos
        )?;
    }
    out.flush()?;
    check_damage(&bag)
}

fn echo(path: &PathBuf, filter: &MessageFilter, json: bool) -> Result<()> {
    let bag = open_lenient(path)?;
    for wanted in &filter.topics {
        if bag.topic(wanted).is_none() {
            anyhow::bail!("{}: no topic {wanted} in this bag", path.display());
        }
    }
    let mut types = HashMap::new();
    let mut out = BufWriter::new(std::io::stdout().lock());
    let mut line = String::new();
    for m in bag.messages(filter) {
        let (ty, msg) = match types.get_mut(&m.topic_index) {
            Some(entry) => entry,
            None => {
                let ty = bag.message_type(m.topic_index)?.ty;
                let msg = bags::Message::unfilled(&ty);
                types.entry(m.topic_index).or_insert((ty, msg))
            }
        };
        bags::decode_into(ty, m.data, msg).map_err(|source| bags::BagError::Decode {
            topic: m.topic.name.clone(),
            log_time_ns: m.log_time_ns,
            source,
        })?;
        let msg = &*msg;
        line.clear();
        if json {
            line.push_str(&bags::json_line(
                &m.topic.name,
                m.log_time_ns,
                &m.topic.type_name,
                msg,
            ));
        } else {
            line.push_str(&format!(
                "{} {} {} {}",
                m.log_time_ns,
                m.topic.name,
                m.topic.type_name,
                msg.to_json()
            ));
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    out.flush()?;
    check_damage(&bag)
}

/// States on stdout (JSON lines or CSV), the summary on stderr.
fn states(path: &PathBuf, map: &PathBuf, csv: bool) -> Result<()> {
    let states = bags::load_expert_states(path, map)?;
    let mut out = BufWriter::new(std::io::stdout().lock());
    if csv {
        writeln!(
            out,
            "episode,step,log_time_ns,{}",
            states.dimension_names.join(",")
        )?;
    }
    for (episode, trajectory) in states.trajectories.iter().enumerate() {
        for (step, (t, state)) in trajectory
            .log_times_ns
            .iter()
            .zip(&trajectory.states)
            .enumerate()
        {
            if csv {
                let values: Vec<String> = state.iter().map(|v| v.to_string()).collect();
                writeln!(out, "{episode},{step},{t},{}", values.join(","))?;
            } else {
                let values = bags::Value::Array(bags::Array::F64(state.clone())).to_json();
                writeln!(
                    out,
                    "{{\"episode\": {episode}, \"step\": {step}, \"log_time_ns\": {t}, \"state\": {values}}}"
                )?;
            }
        }
    }
    out.flush()?;
    let s = &states.summary;
    eprintln!(
        "{} episodes, {} transitions, states per episode {:?}, {} unaligned steps skipped, {} one-state episodes dropped",
        s.episodes, s.transitions, s.states_per_episode, s.unaligned_steps, s.dropped_short_episodes
    );
    for (k, name) in states.dimension_names.iter().enumerate() {
        eprintln!("  {name}: mean {:.6} std {:.6}", s.mean[k], s.std[k]);
    }
    Ok(())
}

/// Every message is decoded and encoded again, so the output is checked against the
/// definitions it carries (including the built-in ones that replace placeholders).
fn convert(input: &PathBuf, output: &PathBuf, compression: CompressionArg) -> Result<()> {
    let bag = Bag::open(input)?;
    let options = bags::WriterOptions {
        compression: match compression {
            CompressionArg::Zstd => bags::Compression::Zstd,
            CompressionArg::Lz4 => bags::Compression::Lz4,
            CompressionArg::None => bags::Compression::None,
        },
        ..bags::WriterOptions::default()
    };
    let mut writer = bags::BagWriter::create(output, options)?;
    let mut ids = Vec::new();
    for (index, topic) in bag.topics().iter().enumerate() {
        let resolved = bag.message_type(index)?;
        ids.push(writer.add_topic_type(&topic.name, &resolved.ty, &topic.qos)?);
    }
    for m in bag.messages(&MessageFilter::default()) {
        let msg =
            bags::decode(writer.topic_type(ids[m.topic_index]), m.data).map_err(|source| {
                bags::BagError::Decode {
                    topic: m.topic.name.clone(),
                    log_time_ns: m.log_time_ns,
                    source,
                }
            })?;
        writer.write(ids[m.topic_index], m.log_time_ns, &msg)?;
    }
    let dir = writer.finish()?;
    eprintln!(
        "wrote {} messages to {}",
        bag.message_count(),
        dir.display()
    );
    Ok(())
}
