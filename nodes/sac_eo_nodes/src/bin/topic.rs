//! `topic list` and `topic echo`: ROS 2 topic tools over DDS discovery, no ROS install needed.

use std::collections::BTreeMap;
use std::io::Write;
use std::net::IpAddr;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context as _, Result};
use clap::{Parser, Subcommand};
use sac_eo_nodes::dds::{self, DdsNode, DdsOptions, DiscoveredEndpoint, EndpointKind};
use sac_eo_nodes::echo;

/// How often discovery results and readers are polled.
const POLL: Duration = Duration::from_millis(5);
/// How long echo watches discovery before subscribing to one of the suite's topics, so its QoS can
/// follow the writers present (a best-effort writer needs a best-effort reader).
const QOS_PROBE: Duration = Duration::from_millis(1500);

#[derive(Parser)]
#[command(about = "ROS 2 topic tools over DDS (loopback by default)")]
struct Cli {
    /// DDS domain id (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, global = true)]
    domain_id: Option<u16>,
    /// Interface addresses DDS may use, comma separated (default: SAC_EO_DDS_NETWORKS, else 127.0.0.1).
    #[arg(long, global = true, value_delimiter = ',')]
    network: Option<Vec<IpAddr>>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Topics seen through DDS discovery, with type and publisher/subscriber counts.
    List {
        /// How long to listen to discovery before printing.
        #[arg(long, default_value_t = 2.0)]
        wait_s: f64,
        /// Also list DDS topics that are not ROS topics (no `rt/` prefix).
        #[arg(long)]
        all: bool,
    },
    /// Print the messages of a topic, decoded with their message definitions.
    Echo {
        topic: String,
        /// One JSON line per message (`bag echo --json` layout) instead of YAML documents.
        #[arg(long)]
        json: bool,
        /// Exit after the first message.
        #[arg(long)]
        once: bool,
        /// Exit after this many messages.
        #[arg(long)]
        count: Option<u64>,
        /// Message type, e.g. std_msgs/msg/String (default: the suite's type of the topic, else
        /// the type its discovered publishers announce).
        #[arg(long = "type")]
        type_name: Option<String>,
        /// Exit non-zero when no message arrived within this many seconds (default: wait forever).
        #[arg(long)]
        timeout_s: Option<f64>,
        /// Folder of .msg/.srv definitions (a share tree such as a workspace's install/share, or
        /// one package folder), searched before AMENT_PREFIX_PATH and the built-in store;
        /// repeatable.
        #[arg(long = "msg-path", value_name = "DIR")]
        msg_paths: Vec<std::path::PathBuf>,
    },
}

fn main() -> std::process::ExitCode {
    sac_eo_nodes::exit_with("topic", run())
}

fn run() -> Result<()> {
    sac_eo_nodes::init_logging();
    let cli = Cli::parse();
    let options = DdsOptions::from_env_with(cli.domain_id, cli.network)?;
    let node = DdsNode::new(&options, "/", &format!("topic_tool_{}", std::process::id()))?;
    match cli.command {
        Command::List { wait_s, all } => list(&node, seconds("--wait-s", wait_s)?, all),
        Command::Echo {
            topic,
            json,
            once,
            count,
            type_name,
            timeout_s,
            msg_paths,
        } => {
            let limit = if once { Some(1) } else { count };
            let timeout = timeout_s.map(|s| seconds("--timeout-s", s)).transpose()?;
            if let Some(dir) = msg_paths.iter().find(|dir| !dir.is_dir()) {
                bail!("--msg-path {}: not a folder", dir.display());
            }
            echo_topic(&node, &topic, type_name, json, limit, timeout, &msg_paths)
        }
    }
}

fn seconds(flag: &str, value: f64) -> Result<Duration> {
    if !(value.is_finite() && value >= 0.0) {
        bail!("{flag} must be a non-negative number of seconds, got {value}");
    }
    Ok(Duration::from_secs_f64(value))
}

#[derive(Default)]
struct TopicSummary {
    types: Vec<String>,
    publishers: usize,
    subscribers: usize,
}

fn list(node: &DdsNode, wait: Duration, all: bool) -> Result<()> {
    std::thread::sleep(wait);
    let mut topics: BTreeMap<String, TopicSummary> = BTreeMap::new();
    for endpoint in node.discovered_endpoints() {
        let name = match dds::ros_topic_name(&endpoint.dds_topic) {
            Some(name) => name,
            None if all => endpoint.dds_topic.clone(),
            None => continue,
        };
        let type_name = dds::ros_type_name(&endpoint.dds_type).unwrap_or(endpoint.dds_type);
        let summary = topics.entry(name).or_default();
        if !summary.types.contains(&type_name) {
            summary.types.push(type_name);
        }
        match endpoint.kind {
            EndpointKind::Writer => summary.publishers += 1,
            EndpointKind::Reader => summary.subscribers += 1,
        }
    }
    let mut out = std::io::stdout().lock();
    for (name, summary) in &topics {
        writeln!(
            out,
            "{name} [{}] {} publisher{}, {} subscriber{}",
            summary.types.join(", "),
            summary.publishers,
            if summary.publishers == 1 { "" } else { "s" },
            summary.subscribers,
            if summary.subscribers == 1 { "" } else { "s" },
        )?;
    }
    Ok(())
}

fn writers_of<'a>(
    endpoints: &'a [DiscoveredEndpoint],
    dds_topic: &str,
) -> Vec<&'a DiscoveredEndpoint> {
    endpoints
        .iter()
        .filter(|endpoint| endpoint.kind == EndpointKind::Writer && endpoint.dds_topic == dds_topic)
        .collect()
}

fn echo_topic(
    node: &DdsNode,
    topic: &str,
    type_override: Option<String>,
    json: bool,
    limit: Option<u64>,
    timeout: Option<Duration>,
    msg_paths: &[std::path::PathBuf],
) -> Result<()> {
    let started = Instant::now();
    let deadline = timeout.map(|timeout| started + timeout);
    let timed_out = || deadline.is_some_and(|deadline| Instant::now() >= deadline);
    let dds_topic = dds::dds_topic_name(topic);
    let known = dds::known_topic(topic);

    // The type and QoS come from the publishers when there are any; the suite's own topics may
    // be subscribed before any appears (a latched or later publisher still reaches us).
    let mut endpoints = node.discovered_endpoints();
    loop {
        let writers = writers_of(&endpoints, &dds_topic);
        let waited = started.elapsed();
        if !writers.is_empty() || (known.is_some() && waited >= QOS_PROBE) {
            break;
        }
        if timed_out() {
            bail!(
                "no publisher of {topic} discovered within {:.1} s on domain {}",
                waited.as_secs_f64(),
                node.options().domain_id
            );
        }
        std::thread::sleep(POLL);
        endpoints = node.discovered_endpoints();
    }
    let writers = writers_of(&endpoints, &dds_topic);
    let ros_type = match (&type_override, known, writers.first()) {
        (Some(type_name), _, _) => type_name.clone(),
        (None, Some(spec), _) => spec.ros_type_name(),
        (None, None, Some(writer)) => dds::ros_type_name(&writer.dds_type).with_context(|| {
            format!(
                "{topic} carries DDS type {}, which is not a ROS 2 type",
                writer.dds_type
            )
        })?,
        (None, None, None) => unreachable!("the loop above waits for a writer of an unknown topic"),
    };
    let dds_type = dds::dds_type_name(&ros_type)
        .with_context(|| format!("--type {ros_type}: expected pkg/msg/Name"))?;
    let message_type = echo::message_type_with(&ros_type, msg_paths)
        .with_context(|| format!("cannot decode {topic}: no definition of {ros_type}"))?;
    let fallback_qos = known.map_or_else(dds::data_qos, |spec| spec.qos.reader_profile());
    let qos = dds::reader_qos_matching(&writers, fallback_qos);
    let reader = node.raw_reader(topic, &dds_type, &qos)?;

    let mut printed = 0_u64;
    let mut out = std::io::stdout().lock();
    while limit.is_none_or(|limit| printed < limit) {
        let Some(sample) = reader.take()? else {
            if printed == 0 && timed_out() {
                bail!(
                    "no message on {topic} within {:.1} s on domain {}",
                    started.elapsed().as_secs_f64(),
                    node.options().domain_id
                );
            }
            std::thread::sleep(POLL);
            continue;
        };
        let serialized = sample.to_serialized();
        let message = match bags::decode(&message_type, &serialized) {
            Ok(message) => message,
            Err(error) => {
                eprintln!(
                    "topic echo: {topic}: a {} byte sample does not decode as {ros_type}: {error}",
                    serialized.len()
                );
                continue;
            }
        };
        let text = if json {
            let now_ns = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |since| {
                    u64::try_from(since.as_nanos()).unwrap_or(u64::MAX)
                });
            let mut line = bags::json_line(topic, now_ns, &ros_type, &message);
            line.push('\n');
            line
        } else {
            echo::yaml_document(&message)
        };
        out.write_all(text.as_bytes())?;
        out.flush()?;
        printed += 1;
    }
    Ok(())
}
