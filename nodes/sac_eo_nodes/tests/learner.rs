//! The learner node skeleton as a real process: ROS arguments, input checks counted in the
//! status topic, SIGTERM, and the run directory it leaves.

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use ros2_client::Subscription;
use sac_eo_msgs::{EnvSpec, Header, LearnerStatus, Observation, Transition};
use sac_eo_nodes::dds;
use sac_eo_nodes::ros_args::RosArgs;

const LEARNER: &str = env!("CARGO_BIN_EXE_learner");
const DOMAIN: u16 = 20;

fn spec() -> EnvSpec {
    EnvSpec {
        header: Header::now(),
        bridge_id: "bridge-a".into(),
        task: "probe".into(),
        first_env_id: 0,
        num_envs: 2,
        observation_size: 2,
        observation_names: vec!["x".into(), "v".into()],
        action_size: 1,
        action_low: vec![-1.0],
        action_high: vec![1.0],
        episode_length: 2,
        control_timestep: 0.01,
        seed: 1,
    }
}

fn transition(env_id: u32, step: u32, reward: f64) -> Transition {
    Transition {
        header: Header::now(),
        env_id,
        episode: 0,
        step,
        observation: vec![0.0, 0.5],
        action: vec![0.25],
        reward,
        next_observation: vec![0.1, 0.4],
        terminal: false,
        truncated: step == 1,
        fallback_action: false,
    }
}

fn wait_for_status(
    statuses: &Subscription<LearnerStatus>,
    what: &str,
    wanted: impl Fn(&LearnerStatus) -> bool,
) -> LearnerStatus {
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut last = None;
    while let Some(status) = common::take_until(statuses, deadline) {
        if wanted(&status) {
            return status;
        }
        last = Some(status);
    }
    panic!("no status with {what}; last one: {last:#?}");
}

#[test]
fn learner_counts_inputs_in_its_status_and_stops_on_sigterm() {
    let dir = std::env::temp_dir().join(format!("sac_eo_learner_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let run_dir = dir.join("run");
    let params_file = dir.join("params.yaml");
    std::fs::write(
        &params_file,
        format!(
            "/**:\n  ros__parameters:\n    status_rate_hz: 20.0\nlearner:\n  ros__parameters:\n    run_dir: {}\n",
            run_dir.display()
        ),
    )
    .unwrap();
    let learner_command = || {
        let mut command = Command::new(LEARNER);
        command
            .args(["--ros-args", "--params-file"])
            .arg(&params_file)
            .args([
                "-p",
                &format!("domain_id:={DOMAIN}"),
                "-r",
                "__node:=learner",
            ]);
        command
    };
    let mut learner = common::ChildGuard::spawn(&mut learner_command());

    let mut bridge = common::node_on(DOMAIN, "test_bridge");
    let statuses = bridge
        .subscription::<LearnerStatus>(dds::LEARNER_STATUS)
        .unwrap();
    let first = wait_for_status(&statuses, "phase waiting_for_spec", |s| {
        s.phase == "waiting_for_spec"
    });
    assert_eq!(first.env_steps, 0);
    assert!(first.last_episode_return.is_nan());

    let spec_publisher = bridge.publisher::<EnvSpec>(dds::ENV_SPEC).unwrap();
    let observations = bridge.publisher::<Observation>(dds::OBSERVATION).unwrap();
    let transitions = bridge.publisher::<Transition>(dds::TRANSITION).unwrap();
    spec_publisher.publish(spec()).unwrap();
    common::within(Duration::from_secs(30), "the learner's readers", async {
        observations.wait_for_subscription(bridge.node()).await;
        transitions.wait_for_subscription(bridge.node()).await;
    });
    wait_for_status(&statuses, "phase collecting", |s| s.phase == "collecting");
    observations
        .publish(Observation {
            header: Header::now(),
            env_id: 0,
            episode: 0,
            observation: vec![0.0, 0.5],
        })
        .unwrap();
    let mut wrong_size = transition(1, 0, 1.0);
    wrong_size.observation.push(0.0);
    let mut non_finite = transition(1, 0, 1.0);
    non_finite.next_observation[1] = f64::INFINITY;
    for message in [
        transition(0, 0, 1.5),
        wrong_size,
        non_finite,
        transition(7, 0, 1.0),
        transition(0, 1, 2.25),
        transition(0, 1, 2.25),
    ] {
        transitions.publish(message).unwrap();
    }
    let counted = wait_for_status(&statuses, "two accepted steps and four rejections", |s| {
        s.env_steps == 2 && s.dropped_out_of_order == 1
    });
    assert_eq!(counted.episodes, 1);
    assert_eq!(counted.last_episode_return, 3.75);
    assert_eq!(
        (
            counted.dropped_wrong_size,
            counted.dropped_non_finite,
            counted.dropped_unknown_env
        ),
        (1, 1, 1)
    );

    let pid = learner.0.id().to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
    let stopped = wait_for_status(&statuses, "phase stopped", |s| s.phase == "stopped");
    assert_eq!(stopped.env_steps, 2);
    let deadline = Instant::now() + Duration::from_secs(10);
    let exit = loop {
        if let Some(status) = learner.0.try_wait().unwrap() {
            break status;
        }
        assert!(Instant::now() < deadline, "learner ignored SIGTERM");
        std::thread::sleep(Duration::from_millis(10));
    };
    assert!(exit.success(), "{exit}");

    // The run directory: parameters that reproduce the run, metrics and a status bag.
    let written = RosArgs::parse([
        "learner",
        "--ros-args",
        "--params-file",
        run_dir.join("params.yaml").to_str().unwrap(),
    ])
    .unwrap()
    .load_parameters("learner")
    .unwrap();
    assert_eq!(written.f64("status_rate_hz").unwrap(), Some(20.0));
    assert_eq!(written.u64("domain_id").unwrap(), Some(u64::from(DOMAIN)));
    assert_eq!(
        written.string("run_dir").unwrap(),
        Some(run_dir.display().to_string())
    );
    let metrics = std::fs::read_to_string(run_dir.join("metrics.csv")).unwrap();
    let rows: Vec<&str> = metrics.lines().collect();
    assert!(
        rows[0]
            .starts_with("header.stamp.sec,header.stamp.nanosec,header.frame_id,phase,env_steps,"),
        "{}",
        rows[0]
    );
    assert!(rows.len() >= 4, "{metrics}");
    assert!(rows.last().unwrap().contains(",stopped,2,"), "{metrics}");
    let bag = bags::Bag::open(run_dir.join("status")).unwrap();
    assert_eq!(bag.message_count(), rows.len() as u64 - 1);
    let ty = bag.message_type(0).unwrap().ty;
    let last = bag
        .messages(&bags::MessageFilter::default())
        .last()
        .unwrap();
    let decoded = bags::decode(&ty, last.data).unwrap();
    assert_eq!(
        decoded.get("phase"),
        Some(&bags::Value::String("stopped".into()))
    );

    // A second run never overwrites the first one's directory.
    let output = learner_command().output().unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("is in use (it has params.yaml)"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn learner_rejects_unknown_parameters_by_name() {
    let output = Command::new(LEARNER)
        .args(["--ros-args", "-p", "batch_sise:=256", "-p", "domain_id:=20"])
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("unknown parameter batch_sise (from -p batch_sise:=256)"),
        "{stderr}"
    );
}
