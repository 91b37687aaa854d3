//! Publishes a rosbag2 bag's messages on live DDS topics, like `ros2 bag play`: raw CDR bytes on
//! the recorded topics (or remapped ones), with the recorded timing scaled by `--rate`, or as
//! fast as the subscribers acknowledge them.

use std::collections::BTreeMap;
use std::net::IpAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use bags::{Bag, MessageFilter};
use clap::Parser;
use ros2_client::qos::{Durability, History};
use sac_eo_nodes::dds::{self, DdsNode, DdsOptions};
use sac_eo_nodes::raw::{RawCdr, RawWriter};

/// In `--as-fast-as-possible` mode, wait for every subscriber to acknowledge after this many
/// messages: reliable delivery with bounded memory, at the pace of the slowest subscriber.
const ACK_BATCH: u64 = 256;
/// Longest single sleep, so that Ctrl-C is noticed promptly during long gaps in a bag.
const MAX_SLEEP: Duration = Duration::from_millis(50);
/// How long the end of a replay waits for the last messages to be acknowledged.
const FINAL_ACK_WAIT: Duration = Duration::from_secs(5);
/// Deleted writers are announced to the subscribers by the discovery thread: a moment for that
/// before the process ends, or they notice only when this participant's lease runs out (50 s).
const WITHDRAWAL_TIME: Duration = Duration::from_millis(200);
/// How often a replay held up by a subscriber's acknowledgments says so.
const SLOW_ACK_REPORT: Duration = Duration::from_secs(5);

#[derive(Parser)]
#[command(about = "Replay a rosbag2 bag on live DDS topics (like ros2 bag play)")]
struct Args {
    /// Bag folder, metadata.yaml, .mcap or .db3 file.
    bag: PathBuf,
    /// Playback speed factor on the recorded timing.
    #[arg(long, default_value_t = 1.0)]
    rate: f64,
    /// Ignore the recorded timing: wait for subscribers, then publish as fast as they
    /// acknowledge.
    #[arg(long, conflicts_with = "rate")]
    as_fast_as_possible: bool,
    /// Start only when every replayed topic has a matched subscriber.
    #[arg(long)]
    wait_for_subscribers: bool,
    /// Give up waiting for subscribers after this many seconds.
    #[arg(long, default_value_t = 30.0)]
    wait_timeout_s: f64,
    /// Replay again and again until interrupted.
    #[arg(long = "loop")]
    repeat: bool,
    /// Replay only these topics (default: all).
    #[arg(long, num_args = 1..)]
    topics: Vec<String>,
    /// Publish topic FROM as TO, e.g. --remap /walker/state:=/expert/state.
    #[arg(long, value_name = "FROM:=TO")]
    remap: Vec<String>,
    /// DDS domain id (default: ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    domain_id: Option<u16>,
    /// Interface addresses DDS may use, comma separated (default: SAC_EO_DDS_NETWORKS, else 127.0.0.1).
    #[arg(long, value_delimiter = ',')]
    network: Option<Vec<IpAddr>>,
}

struct ReplayTopic {
    name: String,
    writer: RawWriter,
}

fn parse_remaps(remaps: &[String]) -> Result<BTreeMap<String, String>> {
    remaps
        .iter()
        .map(|remap| match remap.split_once(":=") {
            Some((from, to)) if from.starts_with('/') && to.starts_with('/') => {
                Ok((from.to_owned(), to.to_owned()))
            }
            _ => bail!("--remap {remap:?}: expected /from:=/to with absolute topic names"),
        })
        .collect()
}

/// The QoS to offer: the suite's own for its topics; otherwise reliable (it matches reliable and
/// best-effort readers alike), transient local only where the recording says so.
fn offered_qos(topic: &bags::Topic, published_name: &str) -> ros2_client::QosProfile {
    if let Some(spec) = dds::known_topic(published_name) {
        return spec.qos.profile();
    }
    let latched = topic
        .qos
        .iter()
        .any(|profile| profile.durability == "transient_local");
    dds::qos(
        if latched {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        },
        History::KeepLast {
            depth: dds::DATA_HISTORY_DEPTH,
        },
    )
}

fn sleep_until(target: Instant, stop: &AtomicBool) {
    loop {
        let now = Instant::now();
        if now >= target || stop.load(Ordering::Relaxed) {
            return;
        }
        std::thread::sleep((target - now).min(MAX_SLEEP));
    }
}

fn wait_for_subscribers(
    topics: &BTreeMap<usize, ReplayTopic>,
    timeout: Duration,
    stop: &AtomicBool,
) -> Result<()> {
    let deadline = Instant::now() + timeout;
    loop {
        let missing: Vec<&str> = topics
            .values()
            .filter(|topic| topic.writer.matched_readers() == 0)
            .map(|topic| topic.name.as_str())
            .collect();
        if missing.is_empty() || stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        if Instant::now() >= deadline {
            bail!(
                "no subscriber matched {} within {:.1} s",
                missing.join(", "),
                timeout.as_secs_f64()
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Waits until every subscriber acknowledged the first `published` messages, saying so now and
/// then while one lags: a replay that stops publishing should tell why.
fn wait_for_acknowledgments(
    topics: &BTreeMap<usize, ReplayTopic>,
    published: u64,
    stop: &AtomicBool,
) -> Result<()> {
    for topic in topics.values() {
        let started = Instant::now();
        let mut next_report = started + SLOW_ACK_REPORT;
        while !topic
            .writer
            .wait_for_acknowledgments(Duration::from_secs(1))?
        {
            if stop.load(Ordering::Relaxed) {
                return Ok(());
            }
            if Instant::now() >= next_report {
                eprintln!(
                    "bag_replay: {}: waiting {:.0} s for {} subscriber(s) to acknowledge the first {published} messages",
                    topic.name,
                    started.elapsed().as_secs_f64(),
                    topic.writer.matched_readers()
                );
                next_report += SLOW_ACK_REPORT;
            }
        }
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    sac_eo_nodes::exit_with("bag_replay", run())
}

fn run() -> Result<()> {
    sac_eo_nodes::init_logging();
    let args = Args::parse();
    if !(args.rate.is_finite() && args.rate > 0.0) {
        bail!("--rate must be a positive number, got {}", args.rate);
    }
    if !(args.wait_timeout_s.is_finite() && args.wait_timeout_s >= 0.0) {
        bail!(
            "--wait-timeout-s must be a non-negative number of seconds, got {}",
            args.wait_timeout_s
        );
    }
    let remaps = parse_remaps(&args.remap)?;
    let bag =
        Bag::open(&args.bag).with_context(|| format!("cannot open bag {}", args.bag.display()))?;
    for wanted in &args.topics {
        if bag.topic(wanted).is_none() {
            let present: Vec<&str> = bag
                .topics()
                .iter()
                .map(|topic| topic.name.as_str())
                .collect();
            bail!(
                "{}: no topic {wanted} in this bag (it has {})",
                args.bag.display(),
                present.join(", ")
            );
        }
    }

    let stop = Arc::new(AtomicBool::new(false));
    let handler_flag = stop.clone();
    ctrlc::set_handler(move || handler_flag.store(true, Ordering::Relaxed))
        .context("cannot install the SIGINT/SIGTERM handler")?;

    let options = DdsOptions::from_env_with(args.domain_id, args.network)?;
    let node = DdsNode::new(&options, "/", "bag_replay")?;
    let mut topics = BTreeMap::new();
    for (index, topic) in bag.topics().iter().enumerate() {
        if !args.topics.is_empty() && !args.topics.contains(&topic.name) {
            continue;
        }
        let name = remaps
            .get(&topic.name)
            .cloned()
            .unwrap_or_else(|| topic.name.clone());
        let dds_type = dds::dds_type_name(&topic.type_name).with_context(|| {
            format!(
                "topic {}: type {:?} is not a ROS 2 type name",
                topic.name, topic.type_name
            )
        })?;
        let writer = node.raw_writer(&name, &dds_type, &offered_qos(topic, &name))?;
        topics.insert(index, ReplayTopic { name, writer });
    }
    if topics.is_empty() {
        bail!(
            "{}: nothing to replay (the bag has no topics)",
            args.bag.display()
        );
    }
    if args.wait_for_subscribers || args.as_fast_as_possible {
        wait_for_subscribers(&topics, Duration::from_secs_f64(args.wait_timeout_s), &stop)?;
    }

    let filter = MessageFilter::topics(args.topics.iter().cloned());
    let started = Instant::now();
    let mut published = 0_u64;
    let mut skipped = Vec::new();
    'replay: loop {
        let pass_start = Instant::now();
        let first_ns = bag.start_time_ns();
        for message in bag.messages(&filter) {
            if stop.load(Ordering::Relaxed) {
                break 'replay;
            }
            let topic = &topics[&message.topic_index];
            if !args.as_fast_as_possible {
                let offset_ns = message.log_time_ns.saturating_sub(first_ns) as f64 / args.rate;
                sleep_until(pass_start + Duration::from_nanos(offset_ns as u64), &stop);
            }
            match RawCdr::from_serialized(message.data) {
                Ok(sample) if !sample.big_endian => topic.writer.write(sample)?,
                Ok(_) => {
                    skipped.push(format!(
                        "{} at {} ns: big-endian CDR cannot be republished",
                        topic.name, message.log_time_ns
                    ));
                    continue;
                }
                Err(error) => {
                    skipped.push(format!(
                        "{} at {} ns: {error}",
                        topic.name, message.log_time_ns
                    ));
                    continue;
                }
            }
            published += 1;
            if args.as_fast_as_possible && published.is_multiple_of(ACK_BATCH) {
                wait_for_acknowledgments(&topics, published, &stop)?;
            }
        }
        if !args.repeat {
            break;
        }
    }
    let deadline = Instant::now() + FINAL_ACK_WAIT;
    for topic in topics.values() {
        let left = deadline.saturating_duration_since(Instant::now());
        if !topic.writer.wait_for_acknowledgments(left)? {
            eprintln!(
                "bag_replay: {}: not every subscriber acknowledged the last messages",
                topic.name
            );
        }
    }
    eprintln!(
        "bag_replay: published {published} messages on {} topics in {:.2} s",
        topics.len(),
        started.elapsed().as_secs_f64()
    );
    drop(topics);
    std::thread::sleep(WITHDRAWAL_TIME);
    if !skipped.is_empty() {
        bail!(
            "{} messages could not be replayed:\n{}",
            skipped.len(),
            skipped.join("\n")
        );
    }
    Ok(())
}
