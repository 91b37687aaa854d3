//! `bag`: inspect, print, convert rosbag2 bags and extract expert states from them.

use std::collections::HashMap;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use std::sync::Arc;

use anyhow::Result;
use bags::{Bag, MessageFilter, OpenOptions, SearchPath};
use clap::{Args, Parser, Subcommand, ValueEnum};

/// Exit status when a topic the user named (`--topic`) could not be decoded; everything that
/// could be decoded was printed.
const EXIT_UNDECODABLE: u8 = 3;

/// A topic the user named could not be decoded (exit status [`EXIT_UNDECODABLE`]).
#[derive(Debug)]
struct Undecodable(String);

impl std::fmt::Display for Undecodable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Undecodable {}

/// Where definitions the bag lacks are looked for.
#[derive(Args, Clone)]
struct Lookup {
    /// A folder of ROS interface definitions (a share tree of <package>/msg/*.msg and
    /// <package>/srv/*.srv, or one package folder), searched after the bag's own definitions
    /// and before AMENT_PREFIX_PATH and the built-in store (repeatable).
    #[arg(long = "msg-path", value_name = "DIR")]
    msg_paths: Vec<PathBuf>,
}

impl Lookup {
    fn search_path(&self) -> Result<Arc<SearchPath>> {
        for dir in &self.msg_paths {
            if !dir.is_dir() {
                anyhow::bail!("--msg-path {}: not a folder", dir.display());
            }
        }
        Ok(if self.msg_paths.is_empty() {
            SearchPath::from_env()
        } else {
            Arc::new(SearchPath::new(&self.msg_paths))
        })
    }
}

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
    /// Storage, version, duration, message counts and per-topic type, count, QoS and where its
    /// definition came from.
    Info {
        path: PathBuf,
        #[command(flatten)]
        lookup: Lookup,
    },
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
        /// Stop at the first message that cannot be decoded (default: skip its topic, say so
        /// on stderr, print the rest).
        #[arg(long)]
        strict: bool,
        #[command(flatten)]
        lookup: Lookup,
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
        /// Fail on a message of a mapped topic that cannot be decoded (default: skip it).
        #[arg(long)]
        strict: bool,
        #[command(flatten)]
        lookup: Lookup,
    },
    /// Convert any readable bag into a Jazzy MCAP bag folder (metadata.yaml v9).
    Convert {
        input: PathBuf,
        output: PathBuf,
        #[arg(long, value_enum, default_value = "zstd")]
        compression: CompressionArg,
        /// Fail on a topic or message that cannot be decoded (default: copy its raw messages
        /// unchanged, with the bag's own definition).
        #[arg(long)]
        strict: bool,
        #[command(flatten)]
        lookup: Lookup,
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
        Command::Info { path, lookup } => info(&path, &lookup),
        Command::Echo {
            path,
            topics,
            json,
            start_ns,
            end_ns,
            strict,
            lookup,
        } => echo(
            &path,
            &MessageFilter {
                topics,
                start_ns,
                end_ns,
            },
            json,
            strict,
            &lookup,
        ),
        Command::States {
            path,
            map,
            csv,
            strict,
            lookup,
        } => states(&path, &map, csv, strict, &lookup),
        Command::Convert {
            input,
            output,
            compression,
            strict,
            lookup,
        } => convert(&input, &output, compression, strict, &lookup),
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
            if e.downcast_ref::<Undecodable>().is_some() {
                ExitCode::from(EXIT_UNDECODABLE)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

fn open_lenient(path: &PathBuf, lookup: &Lookup) -> Result<Bag> {
    let search = lookup.search_path()?;
    Ok(Bag::open_with(
        path,
        &OpenOptions {
            keep_readable_prefix: true,
        },
    )?
    .with_search_path(search))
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

fn info(path: &PathBuf, lookup: &Lookup) -> Result<()> {
    let bag = open_lenient(path, lookup)?;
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
    if bag.message_count() == 0 {
        // rosbag2 writes INT64_MAX as the start of an empty bag: no time to show.
        writeln!(out, "Duration:          0s (the bag is empty)")?;
        writeln!(out, "Start:             none (no messages)")?;
        writeln!(out, "End:               none (no messages)")?;
    } else {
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
    }
    writeln!(out, "Messages:          {}", bag.message_count())?;
    writeln!(out, "Topic information:")?;
    for (index, t) in bag.topics().iter().enumerate() {
        let definition = match bag.message_type(index) {
            // The bag's own text, with types it leaves out (e.g. service_msgs/ServiceEventInfo
            // of a service event) from elsewhere.
            Ok(resolved)
                if resolved.note.is_none()
                    && t.definition.is_some()
                    && resolved.source != bags::TypeSource::Definition =>
            {
                format!("the bag, completed from {}", resolved.source)
            }
            Ok(resolved) => resolved.source.to_string(),
            Err(_) => "none found (give it with --msg-path DIR)".to_string(),
        };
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
            "  Topic: {} | Type: {} | Count: {} | Serialization Format: {} | QoS: {} | Definition: {}",
            t.name, t.type_name, t.message_count, t.serialization_format, qos, definition
        )?;
    }
    out.flush()?;
    check_damage(&bag)
}

/// Messages of one topic that were not decoded, and the first reason.
struct Skipped {
    count: u64,
    reason: String,
}

/// One line per topic with undecodable messages; an error (exit status 3) when the user named
/// one of them with `--topic`.
fn report_skipped(
    bag: &Bag,
    skipped: &HashMap<usize, Skipped>,
    named: &[String],
    what: &str,
) -> Result<()> {
    let mut indices: Vec<&usize> = skipped.keys().collect();
    indices.sort();
    let mut failed_named = Vec::new();
    for index in indices {
        let s = &skipped[index];
        let t = &bag.topics()[*index];
        eprintln!(
            "bag: warning: topic {} ({}): {} of {} messages {what}: {}",
            t.name, t.type_name, s.count, t.message_count, s.reason
        );
        if named.contains(&t.name) {
            failed_named.push(t.name.clone());
        }
    }
    if !failed_named.is_empty() {
        return Err(Undecodable(format!(
            "{} of the topics named could not be decoded: {}",
            failed_named.len(),
            failed_named.join(", ")
        ))
        .into());
    }
    Ok(())
}

fn echo(
    path: &PathBuf,
    filter: &MessageFilter,
    json: bool,
    strict: bool,
    lookup: &Lookup,
) -> Result<()> {
    let bag = open_lenient(path, lookup)?;
    for wanted in &filter.topics {
        if bag.topic(wanted).is_none() {
            anyhow::bail!("{}: no topic {wanted} in this bag", path.display());
        }
    }
    if bag.message_count() == 0 {
        eprintln!("bag: the bag {} has no messages", path.display());
    }
    // Per topic: its type and a message reused across decodes, or None when it has no type.
    let mut types: HashMap<usize, Option<(Arc<bags::MessageType>, bags::Message)>> = HashMap::new();
    let mut skipped: HashMap<usize, Skipped> = HashMap::new();
    let mut out = BufWriter::new(std::io::stdout().lock());
    let mut line = String::new();
    for m in bag.messages(filter) {
        let slot =
            types
                .entry(m.topic_index)
                .or_insert_with(|| match bag.message_type(m.topic_index) {
                    Ok(resolved) => {
                        let msg = bags::Message::unfilled(&resolved.ty);
                        Some((resolved.ty, msg))
                    }
                    Err(e) => {
                        skipped.insert(
                            m.topic_index,
                            Skipped {
                                count: 0,
                                reason: e.to_string(),
                            },
                        );
                        None
                    }
                });
        let Some((ty, msg)) = slot else {
            if strict {
                let reason = &skipped[&m.topic_index].reason;
                anyhow::bail!("{reason}");
            }
            skipped.get_mut(&m.topic_index).expect("noted").count += 1;
            continue;
        };
        if let Err(source) = bags::decode_into(ty, m.data, msg) {
            let error = bags::BagError::Decode {
                topic: m.topic.name.clone(),
                log_time_ns: m.log_time_ns,
                source,
            };
            if strict {
                return Err(error.into());
            }
            skipped
                .entry(m.topic_index)
                .or_insert_with(|| Skipped {
                    count: 0,
                    reason: error.to_string(),
                })
                .count += 1;
            continue;
        }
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
    // The per-topic lines first, then a damaged file's error, then a named topic's.
    let named = report_skipped(&bag, &skipped, &filter.topics, "not decoded");
    check_damage(&bag)?;
    named
}

/// States on stdout (JSON lines or CSV), the summary on stderr.
fn states(path: &PathBuf, map: &PathBuf, csv: bool, strict: bool, lookup: &Lookup) -> Result<()> {
    let mapping = bags::Mapping::from_file(map)?;
    let bag = Bag::open(path)?.with_search_path(lookup.search_path()?);
    let states = bags::states::extract_with(
        &bag,
        &mapping,
        map,
        &bags::states::ExtractOptions { strict },
    )?;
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
        "{} episodes, {} transitions, states per episode {:?}, {} unaligned steps skipped, {} one-state episodes dropped, {} undecodable messages left out",
        s.episodes, s.transitions, s.states_per_episode, s.unaligned_steps, s.dropped_short_episodes, s.undecodable_messages
    );
    for (k, name) in states.dimension_names.iter().enumerate() {
        eprintln!("  {name}: mean {:.6} std {:.6}", s.mean[k], s.std[k]);
    }
    Ok(())
}

/// Every message is decoded and encoded again, so the output is checked against the
/// definitions it carries (including the ones found for placeholders). Without `--strict`,
/// topics with no usable definition and messages that do not decode are copied unchanged.
fn convert(
    input: &PathBuf,
    output: &PathBuf,
    compression: CompressionArg,
    strict: bool,
    lookup: &Lookup,
) -> Result<()> {
    let bag = Bag::open(input)?.with_search_path(lookup.search_path()?);
    let options = bags::WriterOptions {
        compression: match compression {
            CompressionArg::Zstd => bags::Compression::Zstd,
            CompressionArg::Lz4 => bags::Compression::Lz4,
            CompressionArg::None => bags::Compression::None,
        },
        ..bags::WriterOptions::default()
    };
    // Written beside `output` and moved there complete: a failure leaves no partial bag.
    let mut writer = bags::BagWriter::create_atomic(output, options)?;
    let mut ids = Vec::new();
    let mut raw = Vec::new();
    let mut skipped: HashMap<usize, Skipped> = HashMap::new();
    for (index, topic) in bag.topics().iter().enumerate() {
        match bag.message_type(index) {
            Ok(resolved) => {
                ids.push(writer.add_topic_type(&topic.name, &resolved.ty, &topic.qos)?);
                raw.push(false);
            }
            Err(e) if !strict => {
                let (encoding, text) = match &topic.definition {
                    Some(text) if topic.definition_encoding.is_empty() => {
                        ("ros2msg", text.as_str())
                    }
                    Some(text) => (topic.definition_encoding.as_str(), text.as_str()),
                    None => ("", ""),
                };
                ids.push(writer.add_topic_raw(
                    &topic.name,
                    &topic.type_name,
                    encoding,
                    text,
                    &topic.qos,
                )?);
                raw.push(true);
                skipped.insert(
                    index,
                    Skipped {
                        count: 0,
                        reason: e.to_string(),
                    },
                );
            }
            Err(e) => return Err(e.into()),
        }
    }
    for m in bag.messages(&MessageFilter::default()) {
        let id = ids[m.topic_index];
        if raw[m.topic_index] {
            writer.write_raw(id, m.log_time_ns, m.data)?;
            skipped.get_mut(&m.topic_index).expect("noted").count += 1;
            continue;
        }
        match bags::decode(writer.topic_type(id), m.data) {
            Ok(msg) => writer.write(id, m.log_time_ns, &msg)?,
            Err(source) => {
                let error = bags::BagError::Decode {
                    topic: m.topic.name.clone(),
                    log_time_ns: m.log_time_ns,
                    source,
                };
                if strict {
                    return Err(error.into());
                }
                writer.write_raw(id, m.log_time_ns, m.data)?;
                skipped
                    .entry(m.topic_index)
                    .or_insert_with(|| Skipped {
                        count: 0,
                        reason: error.to_string(),
                    })
                    .count += 1;
            }
        }
    }
    let dir = writer.finish()?;
    eprintln!(
        "wrote {} messages to {}",
        bag.message_count(),
        dir.display()
    );
    report_skipped(&bag, &skipped, &[], "copied unchanged (not decoded)")
}
