//! `bag_replay` publishing a bag written here, received by Rust subscribers and `topic echo`.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use bags::Qos;
use ros2_client::Subscription;
use sac_eo_msgs::{ExpertState, Header, RosMessage, Time};
use sac_eo_nodes::dds::{self, QosKind, TopicSpec};

const BAG_REPLAY: &str = env!("CARGO_BIN_EXE_bag_replay");
const TOPIC: &str = env!("CARGO_BIN_EXE_topic");
const STATES: u32 = 40;
const SPACING_NS: u64 = 25_000_000;
const START_NS: u64 = 1_700_000_000_000_000_000;
/// RustDDS participants announce a 50 s lease; its end removes a writer that left silently.
const WRITER_GONE_WITHIN: Duration = Duration::from_secs(80);

fn expert_state(index: u32) -> ExpertState {
    let stamp_ns = START_NS + u64::from(index) * SPACING_NS;
    ExpertState {
        header: Header {
            stamp: Time {
                sec: (stamp_ns / 1_000_000_000) as i32,
                nanosec: (stamp_ns % 1_000_000_000) as u32,
            },
            frame_id: "expert".into(),
        },
        episode: index / 10,
        step: index % 10,
        state: vec![f64::from(index) / 7.0, -0.5, 1e-12 * f64::from(index)],
        terminal: index % 10 == 9,
    }
}

/// A bag with 40 expert states 25 ms apart and three std_msgs/String messages in between.
fn write_bag(dir: &Path) -> PathBuf {
    let (mut writer, states) = common::expert_bag_writer(&dir.join("expert_bag"));
    let string_type = bags::builtin_type("std_msgs/msg/String").unwrap();
    let chatter = writer
        .add_topic_type("/chatter", &string_type, &[Qos::reliable(10)])
        .unwrap();
    for index in 0..STATES {
        let time = START_NS + u64::from(index) * SPACING_NS;
        writer
            .write_raw(states, time, &common::serialized(&expert_state(index)))
            .unwrap();
        if index % 15 == 0 {
            let text = bags::Message::from_json(
                &string_type,
                &serde_json::json!({"data": format!("note {index}")}),
            )
            .unwrap();
            writer.write(chatter, time + 1, &text).unwrap();
        }
    }
    writer.finish().unwrap()
}

fn test_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sac_eo_replay_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Takes samples while `child` runs and briefly after, with the arrival time of each.
fn collect_while_running(
    subscription: &Subscription<ExpertState>,
    child: &mut common::ChildGuard,
    limit: Duration,
) -> Vec<(Instant, ExpertState)> {
    let deadline = Instant::now() + limit;
    let mut received = Vec::new();
    loop {
        if let Some(state) = common::take_until(subscription, Instant::now()) {
            received.push((Instant::now(), state));
            continue;
        }
        if let Some(status) = child.0.try_wait().unwrap() {
            assert!(status.success(), "bag_replay failed: {status}");
            break;
        }
        assert!(Instant::now() < deadline, "bag_replay did not finish");
        std::thread::sleep(Duration::from_millis(1));
    }
    while let Some(state) = common::take_until(subscription, Instant::now()) {
        received.push((Instant::now(), state));
    }
    received
}

/// `bag_replay BAG --as-fast-as-possible` of the expert states on `domain_id`.
fn fast_replay(bag: &Path, domain_id: u16) -> Command {
    let mut command = Command::new(BAG_REPLAY);
    command
        .arg(bag)
        .args(["--as-fast-as-possible", "--topics", "/expert/state"])
        .args(["--domain-id", &domain_id.to_string()]);
    command
}

#[test]
fn replays_every_state_as_fast_as_the_subscriber_acknowledges() {
    let dir = test_dir("fast");
    let bag = write_bag(&dir);
    let mut node = common::node_on(27, "replay_sink");
    let subscription = node.subscription::<ExpertState>(dds::EXPERT_STATE).unwrap();
    let mut replay = common::ChildGuard::spawn(fast_replay(&bag, 27).stderr(Stdio::piped()));
    let received = collect_while_running(&subscription, &mut replay, Duration::from_secs(60));
    let states: Vec<ExpertState> = received.into_iter().map(|(_, state)| state).collect();
    let expected: Vec<ExpertState> = (0..STATES).map(expert_state).collect();
    assert_eq!(states, expected);
    let mut stderr = String::new();
    std::io::Read::read_to_string(replay.0.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(
        stderr.contains("published 40 messages on 1 topics"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A subscriber busy elsewhere takes nothing until bag_replay has published, been acknowledged
/// and exited: the samples it had received stay takeable after their writer is gone.
#[test]
fn states_not_yet_taken_when_the_replay_exits_are_kept() {
    let dir = test_dir("untaken");
    let bag = write_bag(&dir);
    let mut node = common::node_on(23, "busy_sink");
    let subscription = node.subscription::<ExpertState>(dds::EXPERT_STATE).unwrap();
    let status = fast_replay(&bag, 23).status().unwrap();
    assert!(status.success(), "bag_replay failed: {status}");
    // Gone from discovery: by its writer's dispose message, or when its participant's lease ends.
    let deadline = Instant::now() + WRITER_GONE_WITHIN;
    while node.discovered_endpoints().iter().any(|endpoint| {
        endpoint.kind == dds::EndpointKind::Writer
            && endpoint.dds_topic == dds::EXPERT_STATE.dds_topic_name()
    }) {
        assert!(
            Instant::now() < deadline,
            "the replay's writer is still discovered {WRITER_GONE_WITHIN:?} after it exited"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut states = Vec::new();
    while let Some(state) = common::take_until(&subscription, Instant::now()) {
        states.push(state);
    }
    let expected: Vec<ExpertState> = (0..STATES).map(expert_state).collect();
    assert_eq!(states, expected);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn replays_with_the_recorded_timing_scaled_and_remapped() {
    const RATE: f64 = 2.0;
    let dir = test_dir("timed");
    let bag = write_bag(&dir);
    let mut node = common::node_on(28, "replay_sink");
    let remapped = TopicSpec {
        name: "/robot/state",
        type_name: ExpertState::NAME,
        qos: QosKind::Data,
    };
    let subscription = node.subscription::<ExpertState>(remapped).unwrap();
    let mut replay = common::ChildGuard::spawn(
        Command::new(BAG_REPLAY)
            .arg(&bag)
            .args(["--rate", &RATE.to_string(), "--wait-for-subscribers"])
            .args([
                "--remap",
                "/expert/state:=/robot/state",
                "--topics",
                "/expert/state",
            ])
            .args(["--domain-id", "28"]),
    );
    let received = collect_while_running(&subscription, &mut replay, Duration::from_secs(60));
    let states: Vec<&ExpertState> = received.iter().map(|(_, state)| state).collect();
    let expected: Vec<ExpertState> = (0..STATES).map(expert_state).collect();
    assert_eq!(states, expected.iter().collect::<Vec<_>>());
    // Sleeping never makes a replay faster than the bag's span over the rate.
    let span = received.last().unwrap().0 - received[0].0;
    let recorded = Duration::from_nanos(u64::from(STATES - 1) * SPACING_NS);
    assert!(
        span.as_secs_f64() >= 0.9 * recorded.as_secs_f64() / RATE,
        "replayed {recorded:?} of recording in {span:?} at rate {RATE}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn topic_echo_decodes_a_looping_replay() {
    let dir = test_dir("echo");
    let bag = write_bag(&dir);
    let _replay = common::ChildGuard::spawn(Command::new(BAG_REPLAY).arg(&bag).args([
        "--loop",
        "--rate",
        "4",
        "--domain-id",
        "29",
    ]));
    let output = Command::new(TOPIC)
        .args([
            "echo",
            "/expert/state",
            "--json",
            "--count",
            "3",
            "--domain-id",
            "29",
        ])
        .args(["--timeout-s", "30"])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let expected: Vec<serde_json::Value> = (0..STATES)
        .map(|index| serde_json::to_value(expert_state(index)).unwrap())
        .collect();
    let stdout = String::from_utf8(output.stdout).unwrap();
    assert_eq!(stdout.lines().count(), 3, "{stdout}");
    for line in stdout.lines() {
        let line: serde_json::Value = serde_json::from_str(line).unwrap();
        assert_eq!(line["type"], "sac_eo_msgs/msg/ExpertState");
        assert!(expected.contains(&line["msg"]), "{line}");
    }
    let output = Command::new(TOPIC)
        .args([
            "echo",
            "/chatter",
            "--json",
            "--once",
            "--domain-id",
            "29",
            "--timeout-s",
            "30",
        ])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let line: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(line["type"], "std_msgs/msg/String");
    assert!(
        line["msg"]["data"].as_str().unwrap().starts_with("note "),
        "{line}"
    );
    drop(_replay);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_arguments_are_reported_before_anything_is_published() {
    let dir = test_dir("bad");
    let bag = write_bag(&dir);
    let run = |args: &[&str]| {
        let output = Command::new(BAG_REPLAY)
            .arg(&bag)
            .args(args)
            .output()
            .unwrap();
        assert!(!output.status.success());
        String::from_utf8_lossy(&output.stderr).into_owned()
    };
    let stderr = run(&["--topics", "/missing", "--domain-id", "22"]);
    assert!(
        stderr.contains("no topic /missing in this bag (it has "),
        "{stderr}"
    );
    let stderr = run(&["--rate", "0", "--domain-id", "22"]);
    assert!(
        stderr.contains("--rate must be a positive number, got 0"),
        "{stderr}"
    );
    let stderr = run(&["--remap", "expert:=x", "--domain-id", "22"]);
    assert!(stderr.contains("--remap \"expert:=x\""), "{stderr}");
    let stderr = run(&[
        "--wait-for-subscribers",
        "--wait-timeout-s",
        "1",
        "--domain-id",
        "22",
    ]);
    assert!(stderr.contains("no subscriber matched"), "{stderr}");
    let output = Command::new(BAG_REPLAY)
        .arg(dir.join("no_such_bag"))
        .output()
        .unwrap();
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("cannot open bag"));
    std::fs::remove_dir_all(&dir).unwrap();
}
