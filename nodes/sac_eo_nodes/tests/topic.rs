//! `topic list` and `topic echo` against publishers in this process, over real DDS.

mod common;

use std::process::{Command, Output};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use sac_eo_msgs::{Header, LearnerStatus, RosMessage, Time};
use sac_eo_nodes::dds;
use sac_eo_nodes::raw::RawCdr;
use serde_json::Value;

const TOPIC: &str = env!("CARGO_BIN_EXE_topic");

fn status(env_steps: u64) -> LearnerStatus {
    LearnerStatus {
        header: Header {
            stamp: Time {
                sec: 1_700_000_000,
                nanosec: 123,
            },
            frame_id: String::new(),
        },
        phase: "training".into(),
        env_steps,
        updates: env_steps / 2,
        episodes: 3,
        last_episode_return: 412.5,
        last_eval_return: f64::NAN,
        eps_k: 1.0 / 3.0,
        delta_max: 0.02,
        alpha: 0.1,
        critic_loss: 1.5e-3,
        actor_loss: -2.25,
        model_loss: 0.125,
        j_pi_action_gradient: 0.5,
        expert_action_gradient: 0.25,
        updates_per_s: 80.0,
        env_steps_per_s: 160.0,
        expert_states: 4000,
        dropped_wrong_size: 1,
        dropped_non_finite: 2,
        dropped_unknown_env: 3,
        dropped_out_of_order: 4,
        dropped_expert_states: 5,
    }
}

/// Publishes status messages every 20 ms until dropped, like a running learner.
struct StatusPublisher {
    running: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl StatusPublisher {
    fn start(domain_id: u16) -> Self {
        let running = Arc::new(AtomicBool::new(true));
        let flag = running.clone();
        let thread = std::thread::spawn(move || {
            let mut node = common::node_on(domain_id, "status_source");
            let publisher = node
                .publisher::<LearnerStatus>(dds::LEARNER_STATUS)
                .unwrap();
            let mut env_steps = 0;
            while flag.load(Ordering::Relaxed) {
                publisher.publish(status(env_steps)).unwrap();
                env_steps += 10;
                std::thread::sleep(Duration::from_millis(20));
            }
        });
        Self {
            running,
            thread: Some(thread),
        }
    }
}

impl Drop for StatusPublisher {
    fn drop(&mut self) {
        self.running.store(false, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

fn topic(args: &[&str]) -> Output {
    Command::new(TOPIC).args(args).output().expect("topic runs")
}

fn stdout_of(output: &Output) -> String {
    assert!(
        output.status.success(),
        "topic failed: {}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout.clone()).unwrap()
}

#[test]
fn echo_json_once_prints_every_field_of_the_status() {
    let _source = StatusPublisher::start(23);
    let output = topic(&[
        "echo",
        "/learner/status",
        "--json",
        "--once",
        "--domain-id",
        "23",
        "--timeout-s",
        "30",
    ]);
    let stdout = stdout_of(&output);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 1, "{stdout}");
    let line: Value = serde_json::from_str(lines[0]).unwrap();
    assert_eq!(line["topic"], "/learner/status");
    assert_eq!(line["type"], "sac_eo_msgs/msg/LearnerStatus");
    let received = &line["msg"];
    let env_steps = received["env_steps"].as_u64().unwrap();
    let mut expected = serde_json::to_value(status(env_steps)).unwrap();
    // JSON has no NaN: the dynamic renderer writes it as the string "NaN" (bag echo layout).
    expected["last_eval_return"] = Value::from("NaN");
    assert_eq!(*received, expected);
    // serde_json's map is sorted: compare the sets of names.
    let keys: std::collections::BTreeSet<&str> = received
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    let fields: std::collections::BTreeSet<&str> = LearnerStatus::DEFINITION
        .lines()
        .map(|line| line.split('#').next().unwrap_or("").trim())
        .filter(|line| !line.is_empty())
        .filter_map(|line| line.split_whitespace().nth(1))
        .collect();
    assert_eq!(keys, fields, "every field of LearnerStatus.msg");
}

#[test]
fn echo_prints_yaml_documents_and_list_shows_the_topic() {
    let _source = StatusPublisher::start(26);
    let output = topic(&[
        "echo",
        "/learner/status",
        "--count",
        "2",
        "--domain-id",
        "26",
        "--timeout-s",
        "30",
    ]);
    let stdout = stdout_of(&output);
    assert_eq!(stdout.matches("---\n").count(), 2, "{stdout}");
    assert!(
        stdout.starts_with("header:\n  stamp:\n    sec: 1700000000\n    nanosec: 123\n  frame_id: ''\nphase: training\n"),
        "{stdout}"
    );
    assert!(stdout.contains("last_eval_return: .nan\n"), "{stdout}");
    assert!(stdout.contains("eps_k: 0.3333333333333333\n"), "{stdout}");

    let output = topic(&["list", "--domain-id", "26", "--wait-s", "3"]);
    let stdout = stdout_of(&output);
    assert!(
        stdout.lines().any(|line| line
            == "/learner/status [sac_eo_msgs/msg/LearnerStatus] 1 publisher, 0 subscribers"),
        "{stdout}"
    );
}

#[test]
fn echo_learns_the_type_of_a_foreign_topic_from_discovery() {
    const DOMAIN: u16 = 24;
    let node = common::node_on(DOMAIN, "chatter_source");
    let string_type = bags::builtin_type("std_msgs/msg/String").unwrap();
    let message = bags::Message::from_json(
        &string_type,
        &serde_json::json!({"data": "hello from rust"}),
    )
    .unwrap();
    let sample = RawCdr::from_serialized(&bags::encode(&message, false).unwrap()).unwrap();
    let writer = node
        .raw_writer("/chatter", "std_msgs::msg::dds_::String_", &dds::data_qos())
        .unwrap();
    let mut echo = common::ChildGuard::spawn(
        Command::new(TOPIC)
            .args([
                "echo",
                "/chatter",
                "--json",
                "--once",
                "--domain-id",
                "24",
                "--timeout-s",
                "30",
            ])
            .stdout(std::process::Stdio::piped()),
    );
    // Keep publishing until the echo has subscribed and printed one.
    let status = loop {
        writer.write(sample.clone()).unwrap();
        if let Some(status) = echo.0.try_wait().unwrap() {
            break status;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status}");
    let mut stdout = String::new();
    std::io::Read::read_to_string(echo.0.stdout.as_mut().unwrap(), &mut stdout).unwrap();
    let line: Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(line["type"], "std_msgs/msg/String");
    assert_eq!(line["msg"], serde_json::json!({"data": "hello from rust"}));
}

#[test]
fn echo_gives_up_with_a_message_when_nothing_arrives() {
    let output = topic(&[
        "echo",
        "/learner/status",
        "--domain-id",
        "25",
        "--timeout-s",
        "2",
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("no message on /learner/status within"),
        "{stderr}"
    );
    let output = topic(&[
        "echo",
        "/not_there",
        "--domain-id",
        "25",
        "--timeout-s",
        "1",
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("no publisher of /not_there discovered"),
        "{stderr}"
    );
}
