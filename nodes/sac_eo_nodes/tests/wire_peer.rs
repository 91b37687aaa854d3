//! `wire_peer` against a Rust stand-in for the bridge, in two processes over real DDS.

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use sac_eo_msgs::{Action, EnvSpec, Header, Observation, Transition};
use sac_eo_nodes::dds;
use serde_json::Value;

const WIRE_PEER: &str = env!("CARGO_BIN_EXE_wire_peer");
const EPISODE_LENGTH: u32 = 4;
const TERMINAL_ENV: u32 = 1;
const TERMINAL_STEP: u32 = 2;

fn spec() -> EnvSpec {
    EnvSpec {
        header: Header::now(),
        bridge_id: "test-bridge-1".into(),
        task: "probe-task".into(),
        first_env_id: 0,
        num_envs: 2,
        observation_size: 2,
        observation_names: vec!["position".into(), "velocity".into()],
        action_size: 3,
        action_low: vec![-1.0, -2.0, 0.0],
        action_high: vec![1.0, 2.0, 0.5],
        episode_length: EPISODE_LENGTH,
        control_timestep: 0.025,
        seed: 7,
    }
}

/// The contract, written out again here so the test does not reuse the binary's code.
fn expected_action(spec: &EnvSpec, env_id: u32, step: u32) -> Vec<f64> {
    (0..spec.action_size as usize)
        .map(|i| {
            let (low, high) = (spec.action_low[i], spec.action_high[i]);
            low + (high - low)
                * (0.5 + 0.4 * (0.37 * step as f64 + 1.3 * i as f64 + env_id as f64).sin())
        })
        .collect()
}

fn state_of(env_id: u32, episode: u32, step: u32) -> Vec<f64> {
    // Values whose shortest decimal form is long, to check the JSON keeps every bit.
    vec![
        f64::from(env_id) + 0.1 * f64::from(step) + 1.0 / 3.0,
        -f64::from(episode) * 1e-7 - 2.0_f64.sqrt(),
    ]
}

#[test]
fn wire_peer_answers_a_rust_bridge_and_prints_every_message() {
    const DOMAIN: u16 = 21;
    const TRANSITIONS: usize = 12;
    let mut child = common::ChildGuard::spawn(
        Command::new(WIRE_PEER)
            .args(["--transitions", &TRANSITIONS.to_string()])
            .args(["--domain-id", &DOMAIN.to_string(), "--timeout-s", "60"])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit()),
    );
    let stdout = child.0.stdout.take().unwrap();
    let printed = std::thread::spawn(move || {
        BufReader::new(stdout)
            .lines()
            .map(|line| serde_json::from_str::<Value>(&line.unwrap()).expect("a JSON line"))
            .collect::<Vec<Value>>()
    });

    let mut bridge = common::node_on(DOMAIN, "test_bridge");
    let spec_publisher = bridge.publisher::<EnvSpec>(dds::ENV_SPEC).unwrap();
    let observation_publisher = bridge.publisher::<Observation>(dds::OBSERVATION).unwrap();
    let transition_publisher = bridge.publisher::<Transition>(dds::TRANSITION).unwrap();
    let actions = bridge.subscription::<Action>(dds::ACTION).unwrap();
    let spec = spec();
    spec_publisher.publish(spec.clone()).unwrap();
    // Samples written before the peer's readers match are not delivered (only EnvSpec is latched).
    common::within(
        Duration::from_secs(30),
        "wire_peer's observation and transition readers",
        async {
            observation_publisher
                .wait_for_subscription(bridge.node())
                .await;
            transition_publisher
                .wait_for_subscription(bridge.node())
                .await;
        },
    );
    common::within(
        Duration::from_secs(30),
        "wire_peer's action writer",
        actions.wait_for_publisher(bridge.node()),
    );

    let mut published_observations = Vec::new();
    let mut published_transitions = Vec::new();
    let mut received_actions = Vec::new();
    let mut episodes = [0_u32; 2];
    for env_id in 0..2 {
        let observation = Observation {
            header: Header::now(),
            env_id,
            episode: 0,
            observation: state_of(env_id, 0, 0),
        };
        observation_publisher.publish(observation.clone()).unwrap();
        published_observations.push(observation);
    }
    let deadline = Instant::now() + Duration::from_secs(30);
    while published_transitions.len() < TRANSITIONS {
        let action = common::take_until(&actions, deadline).unwrap_or_else(|| {
            panic!(
                "no action after {} transitions",
                published_transitions.len()
            )
        });
        let (env_id, episode, step) = (action.env_id, action.episode, action.step);
        assert_eq!(episode, episodes[env_id as usize], "{action:?}");
        assert_eq!(
            action.action,
            expected_action(&spec, env_id, step),
            "{action:?}"
        );
        received_actions.push(action.clone());
        let terminal = env_id == TERMINAL_ENV && step == TERMINAL_STEP;
        let truncated = !terminal && step + 1 == EPISODE_LENGTH;
        let transition = Transition {
            header: Header::now(),
            env_id,
            episode,
            step,
            observation: state_of(env_id, episode, step),
            action: action.action,
            reward: 0.25 * f64::from(step) + 1e-9,
            next_observation: state_of(env_id, episode, step + 1),
            terminal,
            truncated,
            fallback_action: false,
        };
        transition_publisher.publish(transition.clone()).unwrap();
        published_transitions.push(transition);
        if terminal || truncated {
            episodes[env_id as usize] += 1;
            let observation = Observation {
                header: Header::now(),
                env_id,
                episode: episodes[env_id as usize],
                observation: state_of(env_id, episodes[env_id as usize], 0),
            };
            observation_publisher.publish(observation.clone()).unwrap();
            published_observations.push(observation);
        }
    }

    // The peer answers the last transition too, then exits: read actions while it runs.
    let exit_deadline = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Some(action) = common::take_until(&actions, Instant::now()) {
            received_actions.push(action);
        } else if let Some(status) = child.0.try_wait().unwrap() {
            break status;
        } else {
            assert!(Instant::now() < exit_deadline, "wire_peer did not exit");
            std::thread::sleep(Duration::from_millis(1));
        }
    };
    assert!(status.success(), "wire_peer failed: {status}");
    while let Some(action) = common::take_until(&actions, Instant::now()) {
        received_actions.push(action);
    }
    let lines = printed.join().unwrap();

    let by_topic = |topic: &str, key: &str| -> Vec<Value> {
        lines
            .iter()
            .filter(|line| line["topic"] == topic)
            .map(|line| line[key].clone())
            .collect()
    };
    let to_json = |value: &dyn erased::Json| value.json();
    assert_eq!(lines[0]["topic"], dds::ENV_SPEC.name, "EnvSpec comes first");
    assert_eq!(by_topic(dds::ENV_SPEC.name, "msg"), vec![to_json(&spec)]);
    let observations: Vec<Value> = published_observations.iter().map(|o| to_json(o)).collect();
    // The observations published after the last transition the peer waited for may arrive
    // after it exited.
    let printed_observations = by_topic(dds::OBSERVATION.name, "msg");
    assert!(printed_observations.len() >= 2, "{printed_observations:?}");
    assert_eq!(
        printed_observations[..],
        observations[..printed_observations.len()]
    );
    let transitions: Vec<Value> = published_transitions.iter().map(|t| to_json(t)).collect();
    assert_eq!(by_topic(dds::TRANSITION.name, "msg"), transitions);
    let sent = by_topic(dds::ACTION.name, "sent");
    let received: Vec<Value> = received_actions.iter().map(|a| to_json(a)).collect();
    assert_eq!(
        sent.len(),
        received.len(),
        "every action printed as sent arrived: sent {sent:#?}, received {received:#?}"
    );
    assert_eq!(sent, received, "actions arrive unchanged and in order");

    // One answer per observation and per transition that did not end its episode.
    let ending = published_transitions
        .iter()
        .filter(|t| t.terminal || t.truncated)
        .count();
    assert!(
        ending >= 2,
        "the run covers terminal and truncated episodes"
    );
    assert_eq!(
        sent.len(),
        printed_observations.len() + TRANSITIONS - ending,
        "{sent:?}"
    );
    for transition in &published_transitions {
        let answered = sent.iter().any(|action| {
            action["env_id"] == transition.env_id
                && action["episode"] == transition.episode
                && action["step"] == transition.step + 1
        });
        assert_eq!(
            answered,
            !(transition.terminal || transition.truncated),
            "{transition:?}"
        );
    }
}

#[test]
fn wire_peer_fails_with_a_message_when_no_bridge_appears() {
    let output = Command::new(WIRE_PEER)
        .args([
            "--transitions",
            "1",
            "--domain-id",
            "22",
            "--timeout-s",
            "1",
        ])
        .output()
        .expect("wire_peer runs");
    assert!(!output.status.success());
    assert!(output.stdout.is_empty());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains(
            "timed out after 1 s on domain 22: received 0 of 1 transitions (no EnvSpec seen)"
        ),
        "{stderr}"
    );
}

/// Serializes any message through serde_json, as the peer prints it.
mod erased {
    pub trait Json {
        fn json(&self) -> serde_json::Value;
    }

    impl<T: serde::Serialize> Json for T {
        fn json(&self) -> serde_json::Value {
            serde_json::to_value(self).unwrap()
        }
    }
}
