//! The learner node skeleton as a real process: ROS arguments, input checks counted in the
//! status topic, SIGTERM, and the run directory it leaves.

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use ros2_client::{Publisher, Subscription};
use sac_eo_msgs::{EnvSpec, Header, LearnerStatus, Observation, Transition};
use sac_eo_nodes::dds::{self, DdsNode};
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

/// A stand-in bridge on its own participant: the EnvSpec writer and the step-protocol endpoints
/// (Observation and Transition writers, Action reader).
struct StandInBridge {
    node: DdsNode,
    spec: Publisher<EnvSpec>,
    observations: Publisher<Observation>,
    transitions: Publisher<Transition>,
    actions: Subscription<sac_eo_msgs::Action>,
}

impl StandInBridge {
    fn new(domain: u16, name: &str) -> Self {
        let mut node = common::node_on(domain, name);
        Self {
            spec: node.publisher(dds::ENV_SPEC).unwrap(),
            observations: node.publisher(dds::OBSERVATION).unwrap(),
            transitions: node.publisher(dds::TRANSITION).unwrap(),
            actions: node.subscription(dds::ACTION).unwrap(),
            node,
        }
    }

    fn statuses(&mut self) -> Subscription<LearnerStatus> {
        self.node.subscription(dds::LEARNER_STATUS).unwrap()
    }

    /// Publishes `spec` and waits until the learner's readers and Action writer matched ours.
    fn announce(&self, spec: EnvSpec) {
        self.spec.publish(spec).unwrap();
        self.wait_for_learner("the learner's endpoints");
    }

    fn wait_for_learner(&self, what: &str) {
        common::within(Duration::from_secs(30), what, async {
            self.observations
                .wait_for_subscription(self.node.node())
                .await;
            self.transitions
                .wait_for_subscription(self.node.node())
                .await;
            self.actions.wait_for_publisher(self.node.node()).await;
        });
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

    let mut bridge = StandInBridge::new(DOMAIN, "test_bridge");
    let statuses = bridge.statuses();
    let first = wait_for_status(&statuses, "phase waiting_for_spec", |s| {
        s.phase == "waiting_for_spec"
    });
    assert_eq!(first.env_steps, 0);
    assert!(first.last_episode_return.is_nan());

    bridge.announce(spec());
    wait_for_status(&statuses, "phase collecting", |s| s.phase == "collecting");
    bridge
        .observations
        .publish(Observation {
            header: Header::now(),
            env_id: 0,
            episode: 0,
            observation: vec![0.0, 0.5],
        })
        .unwrap();
    // As a bridge does, step only once the learner answered the observation.
    let first_action =
        common::take_until(&bridge.actions, Instant::now() + Duration::from_secs(30))
            .expect("an action for the first observation");
    assert_eq!(
        (first_action.env_id, first_action.episode, first_action.step),
        (0, 0, 0)
    );
    assert!(
        (-1.0..=1.0).contains(&first_action.action[0]),
        "{first_action:?}"
    );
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
        bridge.transitions.publish(message).unwrap();
    }
    // The transition of env 7 waits up to 2 s for an EnvSpec that owns it, then is rejected.
    let counted = wait_for_status(&statuses, "two accepted steps and four rejections", |s| {
        s.env_steps == 2 && s.dropped_out_of_order == 1 && s.dropped_unknown_env == 1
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

    send_sigterm(&learner);
    let stopped = wait_for_status(&statuses, "phase stopped", |s| s.phase == "stopped");
    assert_eq!(stopped.env_steps, 2);
    wait_for_exit(&mut learner);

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
    let plot = std::fs::read_to_string(run_dir.join("learning_curves.svg")).unwrap();
    assert!(plot.starts_with("<svg") && plot.contains("return per episode"));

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
    // RUST_BACKTRACE=1, as many machines set it: still one line, no backtrace.
    let output = Command::new(LEARNER)
        .args(["--ros-args", "-p", "batch_sise:=256", "-p", "domain_id:=20"])
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.starts_with("learner: error: ")
            && stderr.contains("unknown parameter batch_sise (from -p batch_sise:=256)"),
        "{stderr}"
    );
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(!stderr.to_lowercase().contains("backtrace"), "{stderr}");
}

/// A 1-D point on a line: x' = clamp(x + 0.4 a), reward -|x'|, truncated after 25 steps.
struct PointEnv {
    x: f64,
    episode: u32,
    step: u32,
}

const EPISODE_STEPS: u32 = 25;

fn point_spec() -> EnvSpec {
    EnvSpec {
        header: Header::now(),
        bridge_id: "point-bridge".into(),
        task: "point-line".into(),
        first_env_id: 0,
        num_envs: 2,
        observation_size: 1,
        observation_names: vec!["x".into()],
        action_size: 1,
        action_low: vec![-0.5],
        action_high: vec![0.5],
        episode_length: EPISODE_STEPS,
        control_timestep: 0.1,
        seed: 3,
    }
}

fn start_of(env_id: usize) -> f64 {
    if env_id == 0 {
        0.8
    } else {
        -0.6
    }
}

/// Two point envs at their start positions, in episode 0.
fn point_envs() -> Vec<PointEnv> {
    (0..2)
        .map(|env_id| PointEnv {
            x: start_of(env_id),
            episode: 0,
            step: 0,
        })
        .collect()
}

/// Publishes each env's first observation, of a new episode when `next_episode`.
fn reset_all(envs: &mut [PointEnv], bridge: &StandInBridge, next_episode: bool) {
    for (env_id, env) in envs.iter_mut().enumerate() {
        if next_episode {
            env.episode += 1;
        }
        env.step = 0;
        env.x = start_of(env_id);
        bridge
            .observations
            .publish(reset(env_id as u32, env))
            .unwrap();
    }
}

fn reset(env_id: u32, env: &PointEnv) -> Observation {
    Observation {
        header: Header::now(),
        env_id,
        episode: env.episode,
        observation: vec![env.x],
    }
}

/// Steps the envs as the learner's actions arrive, checking each action, for `steps` steps.
fn step_envs(envs: &mut [PointEnv], steps: usize, bridge: &StandInBridge) {
    let deadline = Instant::now() + Duration::from_secs(120);
    for stepped in 0..steps {
        let action = common::take_until(&bridge.actions, deadline)
            .unwrap_or_else(|| panic!("no action after {stepped} steps"));
        let env_id = action.env_id as usize;
        let env = &mut envs[env_id];
        assert_eq!(
            (action.episode, action.step),
            (env.episode, env.step),
            "{action:?}"
        );
        assert_eq!(action.action.len(), 1);
        assert!((-0.5..=0.5).contains(&action.action[0]), "{action:?}");
        let observation = env.x;
        env.x = (env.x + 0.4 * action.action[0]).clamp(-1.0, 1.0);
        let truncated = env.step + 1 == EPISODE_STEPS;
        bridge
            .transitions
            .publish(Transition {
                header: Header::now(),
                env_id: action.env_id,
                episode: env.episode,
                step: env.step,
                observation: vec![observation],
                action: action.action.clone(),
                reward: -env.x.abs(),
                next_observation: vec![env.x],
                terminal: false,
                truncated,
                fallback_action: false,
            })
            .unwrap();
        env.step += 1;
        if truncated {
            env.episode += 1;
            env.step = 0;
            env.x = start_of(env_id);
            bridge
                .observations
                .publish(reset(action.env_id, env))
                .unwrap();
        }
    }
}

/// Asks the learner to stop, as Ctrl-C or `ros2 launch` would.
fn send_sigterm(learner: &common::ChildGuard) {
    let pid = learner.0.id().to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
}

fn wait_for_exit(learner: &mut common::ChildGuard) {
    let deadline = Instant::now() + Duration::from_secs(30);
    let exit = loop {
        if let Some(status) = learner.0.try_wait().unwrap() {
            break status;
        }
        assert!(Instant::now() < deadline, "learner ignored the signal");
        std::thread::sleep(Duration::from_millis(10));
    };
    assert!(exit.success(), "{exit}");
}

#[test]
fn learner_acts_updates_and_checkpoints_against_a_rust_bridge() {
    // Domains are unique within a test binary; test binaries run one after the other.
    const DOMAIN: u16 = 25;
    const STEPS: usize = 300;
    let dir = std::env::temp_dir().join(format!("sac_eo_learning_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let run_dir = dir.join("run");
    let params_file = dir.join("params.yaml");
    std::fs::write(
        &params_file,
        format!(
            "learner:\n  ros__parameters:\n    run_dir: {}\n    status_rate_hz: 20.0\n    expert_topic: true\n    eval_interval_steps: 0\n    sac:\n      hidden: 16\n      batch_size: 32\n      expert_batch_size: 16\n      model_batch_size: 32\n      model_epochs: 1\n      learning_starts: 50\n      threads: 1\n      replay_capacity: 10000\n      model_buffer_capacity: 10000\n",
            run_dir.display()
        ),
    )
    .unwrap();
    let learner_log = dir.join("learner.log");
    let mut learner = common::ChildGuard::spawn(
        Command::new(LEARNER)
            .args(["--ros-args", "--params-file"])
            .arg(&params_file)
            .args(["-p", &format!("domain_id:={DOMAIN}")])
            .stderr(std::fs::File::create(&learner_log).unwrap()),
    );

    let mut bridge = StandInBridge::new(DOMAIN, "point_bridge");
    let statuses = bridge.statuses();
    let experts = bridge
        .node
        .publisher::<sac_eo_msgs::ExpertState>(dds::EXPERT_STATE)
        .unwrap();
    bridge.announce(point_spec());
    common::within(
        Duration::from_secs(30),
        "the learner's expert reader",
        experts.wait_for_subscription(bridge.node.node()),
    );
    wait_for_status(&statuses, "phase collecting", |s| s.phase == "collecting");

    // Two expert episodes that walk from +-0.8 to the origin, and the start of a third that
    // never ends (its publisher stopped mid-episode).
    for episode in 0..3_u32 {
        let start = if episode == 1 { -0.8 } else { 0.8 };
        let steps = if episode == 2 { 4 } else { 10 };
        for step in 0..steps {
            experts
                .publish(sac_eo_msgs::ExpertState {
                    header: Header::now(),
                    episode,
                    step,
                    state: vec![start * (1.0 - f64::from(step) / 9.0)],
                    terminal: step == 9,
                })
                .unwrap();
        }
    }

    let mut envs = point_envs();
    reset_all(&mut envs, &bridge, false);
    step_envs(&mut envs, STEPS, &bridge);

    let trained = wait_for_status(
        &statuses,
        "updates for every step after learning_starts",
        |s| s.env_steps == STEPS as u64 && s.updates >= (STEPS - 50) as u64,
    );
    assert_eq!(trained.phase, "training");
    let finished: u32 = envs.iter().map(|env| env.episode).sum();
    assert_eq!(trained.episodes, finished, "{trained:#?}");
    assert!(
        trained.critic_loss.is_finite() && trained.actor_loss.is_finite(),
        "{trained:#?}"
    );
    assert!(
        trained.model_loss.is_finite() && trained.alpha > 0.0,
        "{trained:#?}"
    );
    assert!(trained.eps_k > 0.0 && trained.eps_k <= 1.0, "{trained:#?}");
    assert!(
        trained.j_pi_action_gradient > 0.0 && trained.expert_action_gradient > 0.0,
        "both terms of the policy loss pull on the actions: {trained:#?}"
    );
    assert_eq!(trained.expert_states, 20, "{trained:#?}");
    assert!(trained.last_episode_return.is_finite() && trained.last_episode_return < 0.0);

    let pid = learner.0.id().to_string();
    assert!(Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    wait_for_status(&statuses, "phase stopped", |s| s.phase == "stopped");
    wait_for_exit(&mut learner);
    let log = std::fs::read_to_string(&learner_log).unwrap();
    assert!(
        log.contains(
            "/expert/state expert episode 2: 4 states and no terminal state, so not in D^e"
        ),
        "{log}"
    );
    let checkpoint = run_dir.join("checkpoint");
    let agent = sac_eo::SacEo::load(&checkpoint).expect("a loadable checkpoint");
    assert_eq!((agent.obs_dim(), agent.act_dim()), (1, 1));
    assert_eq!(agent.counters().env_steps, STEPS as u64);
    let updates_before = agent.counters().updates;

    // Resume: the same run directory, parameters and agent; the envs start new episodes.
    while common::take_until(&bridge.actions, Instant::now() + Duration::from_millis(200)).is_some()
    {
    }
    let mut resumed =
        common::ChildGuard::spawn(Command::new(LEARNER).arg("--resume").arg(&run_dir));
    let restarted = wait_for_status(&statuses, "the resumed run training", |s| {
        s.phase == "training"
    });
    assert_eq!(restarted.env_steps, STEPS as u64);
    assert!(restarted.updates >= updates_before, "{restarted:#?}");
    bridge.wait_for_learner("the resumed learner's endpoints");
    reset_all(&mut envs, &bridge, true);
    step_envs(&mut envs, 50, &bridge);
    wait_for_status(&statuses, "50 more steps, updated", |s| {
        s.env_steps == STEPS as u64 + 50 && s.updates >= updates_before + 50
    });
    send_sigterm(&resumed);
    wait_for_exit(&mut resumed);
    let agent = sac_eo::SacEo::load(&checkpoint).unwrap();
    assert_eq!(agent.counters().env_steps, STEPS as u64 + 50);
    let metrics = std::fs::read_to_string(run_dir.join("metrics.csv")).unwrap();
    assert_eq!(
        metrics.matches("header.stamp.sec,").count(),
        1,
        "one header for both runs"
    );
    assert!(run_dir.join("status").is_dir() && run_dir.join("status.1").is_dir());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn learner_reads_expert_states_from_a_bag_and_rejects_a_mismatched_mapping() {
    // Domains are unique within a test binary.
    const DOMAIN: u16 = 27;
    let dir = std::env::temp_dir().join(format!("sac_eo_expert_bag_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let bag_dir = dir.join("expert");
    let (mut writer, topic) = common::expert_bag_writer(&bag_dir);
    for index in 0..24_u32 {
        let state = sac_eo_msgs::ExpertState {
            header: Header::now(),
            episode: index / 12,
            step: index % 12,
            state: vec![0.8 - 0.05 * f64::from(index % 12), 7.0],
            terminal: index % 12 == 11,
        };
        let time = 1_000_000_000 + u64::from(index) * 10_000_000;
        writer
            .write_raw(topic, time, &common::serialized(&state))
            .unwrap();
    }
    let bag = writer.finish().unwrap();
    let mapping = dir.join("mapping.yaml");
    std::fs::write(
        &mapping,
        "state:\n  /expert/state: state[0:1]\nepisodes: {field: {topic: /expert/state, field: episode}}\n",
    )
    .unwrap();
    let wide_mapping = dir.join("wide.yaml");
    std::fs::write(
        &wide_mapping,
        "state:\n  /expert/state: state[0:2]\nepisodes: {field: {topic: /expert/state, field: episode}}\n",
    )
    .unwrap();
    let run = |run_name: &str, mapping: &std::path::Path| {
        common::ChildGuard::spawn(
            Command::new(LEARNER)
                .args(["--ros-args", "-p"])
                .arg(format!("run_dir:={}", dir.join(run_name).display()))
                .arg("-p")
                .arg(format!("expert_bag:={}", bag.display()))
                .arg("-p")
                .arg(format!("expert_mapping:={}", mapping.display()))
                .args([
                    "-p",
                    &format!("domain_id:={DOMAIN}"),
                    "-p",
                    "sac.hidden:=16",
                ])
                .stderr(std::process::Stdio::piped()),
        )
    };

    let mut bridge = StandInBridge::new(DOMAIN, "expert_bridge");
    let statuses = bridge.statuses();
    bridge.spec.publish(point_spec()).unwrap();

    let mut learner = run("run", &mapping);
    let status = wait_for_status(&statuses, "24 expert states", |s| s.expert_states == 24);
    assert_eq!(status.phase, "collecting");
    send_sigterm(&learner);
    wait_for_exit(&mut learner);
    let mut stderr = String::new();
    std::io::Read::read_to_string(learner.0.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(
        stderr.contains("2 expert trajectories (24 states)"),
        "{stderr}"
    );

    // Two-dimensional expert states for a one-dimensional observation: rejected, named, alive.
    while common::take_until(&statuses, Instant::now() + Duration::from_millis(200)).is_some() {}
    let mut learner = run("wide_run", &wide_mapping);
    let status = wait_for_status(&statuses, "a collecting learner of the wide run", |s| {
        s.phase == "collecting"
    });
    assert_eq!(status.expert_states, 0);
    let counted = wait_for_status(&statuses, "the wide states counted", |s| {
        s.dropped_expert_states > 0
    });
    assert_eq!(counted.expert_states, 0);
    send_sigterm(&learner);
    wait_for_exit(&mut learner);
    let mut stderr = String::new();
    std::io::Read::read_to_string(learner.0.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(
        stderr.contains("expert trajectory of 12 states from ")
            && stderr.contains("expert trajectory 1 rejected: "),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn learner_runs_evaluation_episodes_with_the_deterministic_policy() {
    // Domains are unique within a test binary.
    const DOMAIN: u16 = 28;
    const STEPS: usize = 200;
    let dir = std::env::temp_dir().join(format!("sac_eo_eval_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let run_dir = dir.join("run");
    let mut learner = common::ChildGuard::spawn(
        Command::new(LEARNER)
            .args(["--ros-args", "-p"])
            .arg(format!("run_dir:={}", run_dir.display()))
            .args([
                "-p",
                &format!("domain_id:={DOMAIN}"),
                "-p",
                &format!("eval_interval_steps:={}", 2 * EPISODE_STEPS),
                "-p",
                "eval_episodes:=2",
            ])
            .args([
                "-p",
                "status_rate_hz:=20.0",
                "-p",
                "sac.hidden:=16",
                "-p",
                "sac.batch_size:=32",
            ])
            .args(["-p", "sac.learning_starts:=50", "-p", "sac.threads:=1"])
            .args([
                "-p",
                "sac.replay_capacity:=10000",
                "-p",
                "sac.model_buffer_capacity:=10000",
            ]),
    );
    let mut bridge = StandInBridge::new(DOMAIN, "eval_bridge");
    let statuses = bridge.statuses();
    bridge.announce(point_spec());
    wait_for_status(&statuses, "phase collecting", |s| s.phase == "collecting");
    let mut envs = point_envs();
    reset_all(&mut envs, &bridge, false);
    step_envs(&mut envs, STEPS, &bridge);
    wait_for_status(&statuses, "an evaluation return", |s| {
        s.last_eval_return.is_finite()
    });
    send_sigterm(&learner);
    let stopped = wait_for_status(&statuses, "phase stopped", |s| s.phase == "stopped");
    wait_for_exit(&mut learner);
    assert!(
        stopped.last_eval_return.is_finite() && stopped.last_eval_return < 0.0,
        "{stopped:#?}"
    );
    // After every two learned episodes the next two are evaluated: not learned from.
    assert!(
        stopped.env_steps <= (STEPS as u64) - 2 * u64::from(EPISODE_STEPS),
        "{stopped:#?}"
    );
    let evaluations = std::fs::read_to_string(run_dir.join("evals.csv")).unwrap();
    let mut lines = evaluations.lines();
    assert_eq!(
        lines.next(),
        Some(
            "env_steps,updates,episodes,eval_return,eval_std,eps_k,delta_max,\
             reference_disagreement,expert_disagreement,critic_agreement,actor,returns"
        )
    );
    let rounds: Vec<Vec<&str>> = lines.map(|line| line.split(',').collect()).collect();
    assert!(!rounds.is_empty(), "{evaluations}");
    for (index, round) in rounds.iter().enumerate() {
        let due = 2 * u64::from(EPISODE_STEPS) * (index as u64 + 1);
        assert!(round[0].parse::<u64>().unwrap() >= due, "{evaluations}");
        assert_eq!(round[2], "2", "{evaluations}");
        assert!(matches!(round[10], "0" | "1"), "{evaluations}");
        let returns: Vec<f64> = round[11].split(' ').map(|r| r.parse().unwrap()).collect();
        let mean: f64 = round[3].parse().unwrap();
        assert_eq!(returns.len(), 2, "{evaluations}");
        assert!((mean - (returns[0] + returns[1]) / 2.0).abs() < 1e-3 && mean < 0.0);
    }
    let last_mean: f64 = rounds.last().unwrap()[3].parse().unwrap();
    assert!(
        (stopped.last_eval_return - last_mean).abs() < 1e-3,
        "{evaluations}"
    );
    assert!(stopped.updates > 0, "{stopped:#?}");
    let agent = sac_eo::SacEo::load(&run_dir.join("checkpoint")).unwrap();
    assert_eq!(agent.counters().env_steps, stopped.env_steps);
    // An override the checkpoint's agent cannot take is an error naming it, never ignored.
    let refused = Command::new(LEARNER)
        .arg("--resume")
        .arg(&run_dir)
        .args(["--ros-args", "-p", "sac.hidden:=32"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success()
            && stderr.contains("sac.* parameter differs")
            && stderr.contains("`hidden` = 32: the agent was built with 16"),
        "{stderr}"
    );
    // A resumed run reports its last evaluation until it evaluates again; when learning starts
    // may change.
    let mut resumed =
        common::ChildGuard::spawn(Command::new(LEARNER).arg("--resume").arg(&run_dir).args([
            "--ros-args",
            "-p",
            "status_rate_hz:=20.0",
            "-p",
            "sac.learning_starts:=60",
        ]));
    let first = wait_for_status(&statuses, "the resumed learner's status", |s| {
        s.phase != "stopped" && s.env_steps == stopped.env_steps
    });
    assert!(
        (first.last_eval_return - last_mean).abs() < 1e-3,
        "{first:#?}"
    );
    send_sigterm(&resumed);
    wait_for_exit(&mut resumed);
    let continued = sac_eo::SacEo::load(&run_dir.join("checkpoint")).unwrap();
    assert_eq!(continued.config().learning_starts, 60);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn learner_survives_a_bridge_restart_and_serves_the_new_bridge() {
    // Domains are unique within a test binary.
    const DOMAIN: u16 = 26;
    let dir = std::env::temp_dir().join(format!("sac_eo_restart_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut learner = common::ChildGuard::spawn(
        Command::new(LEARNER)
            .args(["--ros-args", "-p"])
            .arg(format!("run_dir:={}", dir.join("run").display()))
            .args([
                "-p",
                &format!("domain_id:={DOMAIN}"),
                "-p",
                "status_rate_hz:=20.0",
            ])
            .args(["-p", "sac.hidden:=16", "-p", "sac.learning_starts:=1000"]),
    );
    let mut monitor = common::node_on(DOMAIN, "monitor");
    let statuses = monitor
        .subscription::<LearnerStatus>(dds::LEARNER_STATUS)
        .unwrap();
    let mut env_steps = 0;
    for (generation, bridge_id) in ["first-bridge", "second-bridge"].into_iter().enumerate() {
        // Each generation is a new participant, as a restarted bridge process is.
        let bridge = StandInBridge::new(DOMAIN, "point_bridge");
        bridge.announce(EnvSpec {
            bridge_id: bridge_id.into(),
            ..point_spec()
        });
        // The new bridge starts its envs at episode 0 again.
        let mut envs = point_envs();
        // Let the learner take the new spec before the first observation arrives.
        std::thread::sleep(Duration::from_millis(300));
        reset_all(&mut envs, &bridge, false);
        step_envs(&mut envs, 60, &bridge);
        env_steps += 60;
        let status = wait_for_status(&statuses, "every step of this bridge counted", |s| {
            s.env_steps == env_steps
        });
        assert_eq!(
            status.dropped_out_of_order, 0,
            "generation {generation}: {status:#?}"
        );
        drop(bridge);
    }
    send_sigterm(&learner);
    wait_for_exit(&mut learner);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn forged_samples_are_dropped_and_learning_goes_on() {
    // Domains are unique within a test binary.
    const DOMAIN: u16 = 29;
    const FLOOD: u64 = 500;
    let dir = std::env::temp_dir().join(format!("sac_eo_forged_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let run_dir = dir.join("run");
    let learner_log = dir.join("learner.log");
    let mut learner = common::ChildGuard::spawn(
        Command::new(LEARNER)
            .args(["--ros-args", "-p"])
            .arg(format!("run_dir:={}", run_dir.display()))
            .args([
                "-p",
                &format!("domain_id:={DOMAIN}"),
                "-p",
                "status_rate_hz:=20.0",
                "-p",
                "checkpoint_interval_steps:=40",
            ])
            .args(["-p", "sac.hidden:=16", "-p", "sac.learning_starts:=1000"])
            .stderr(std::fs::File::create(&learner_log).unwrap()),
    );
    let mut bridge = StandInBridge::new(DOMAIN, "point_bridge");
    let statuses = bridge.statuses();
    bridge.announce(point_spec());
    wait_for_status(&statuses, "phase collecting", |s| s.phase == "collecting");
    let mut envs = point_envs();
    reset_all(&mut envs, &bridge, false);
    step_envs(&mut envs, 30, &bridge);

    // Well-formed samples for the real env 0 in a far-future episode: from a participant that
    // is not env 0's bridge, and on the bridge's own writer (as one that forges its GUID would).
    let forger = StandInBridge::new(DOMAIN, "forger");
    forger.wait_for_learner("the learner's readers, from the forger");
    let far = envs[0].episode + 100_000;
    let forged = Transition {
        episode: far,
        step: 0,
        observation: vec![0.0],
        action: vec![0.25],
        next_observation: vec![0.1],
        truncated: false,
        ..transition(0, 0, 0.5)
    };
    forger.transitions.publish(forged.clone()).unwrap();
    forger
        .observations
        .publish(Observation {
            header: Header::now(),
            env_id: 0,
            episode: far,
            observation: vec![0.0],
        })
        .unwrap();
    bridge.transitions.publish(forged.clone()).unwrap();
    // And a flood of them: counted, each, but logged in a few lines.
    for step in 1..=FLOOD {
        let flooded = Transition {
            step: step as u32,
            ..forged.clone()
        };
        forger.transitions.publish(flooded).unwrap();
    }
    let dropped = wait_for_status(&statuses, "the forged samples dropped", |s| {
        s.dropped_unknown_env == 2 + FLOOD && s.dropped_out_of_order == 1
    });
    assert_eq!(
        dropped.env_steps, 30,
        "nothing forged was learned: {dropped:#?}"
    );

    // The real stream goes on, through episode ends and resets.
    step_envs(&mut envs, 60, &bridge);
    let status = wait_for_status(&statuses, "every real step counted", |s| s.env_steps == 90);
    assert_eq!(
        (
            status.dropped_unknown_env,
            status.dropped_out_of_order,
            status.dropped_wrong_size
        ),
        (2 + FLOOD, 1, 0),
        "{status:#?}"
    );
    assert!(status.episodes >= 2, "{status:#?}");
    // One line per kind: whichever of the forger's Transition and Observation (two topics,
    // no order between them) arrived first names the owner and the forger.
    let log = std::fs::read_to_string(&learner_log).unwrap();
    let owner = "env 0 belongs to bridge \"point-bridge\"";
    assert!(
        (log.contains(&format!(
            "Transition of env 0 episode {far} step 0: {owner}"
        )) || log.contains(&format!("Observation of env 0 episode {far}: {owner}")))
            && log.contains("this sample came from participant"),
        "{log}"
    );
    let logged = log.matches("rejected: ").count();
    assert!(
        (2..=4).contains(&logged),
        "{logged} lines for {} rejections: {log}",
        FLOOD + 3
    );

    // Killed after its last checkpoint, then resumed: metrics.csv does not repeat the steps in
    // between, and the counters go on.
    learner.0.kill().unwrap();
    learner.0.wait().unwrap();
    let checkpoint = sac_eo::SacEo::load(&run_dir.join("checkpoint")).unwrap();
    let saved_steps = checkpoint.counters().env_steps;
    assert!((40..90).contains(&saved_steps), "{saved_steps}");
    let mut resumed = common::ChildGuard::spawn(
        Command::new(LEARNER)
            .arg("--resume")
            .arg(&run_dir)
            .stderr(std::fs::File::create(dir.join("resumed.log")).unwrap()),
    );
    let first = wait_for_status(&statuses, "the resumed learner's status", |s| {
        s.env_steps == saved_steps
    });
    assert_eq!(
        (first.dropped_unknown_env, first.dropped_out_of_order),
        (2 + FLOOD, 1),
        "{first:#?}"
    );
    send_sigterm(&resumed);
    wait_for_exit(&mut resumed);
    let metrics = std::fs::read_to_string(run_dir.join("metrics.csv")).unwrap();
    let mut lines = metrics.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|cell| *cell == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|line| line.split(',').collect()).collect();
    let steps: Vec<u64> = rows
        .iter()
        .map(|row| row[column("env_steps")].parse().unwrap())
        .collect();
    assert!(
        steps.windows(2).all(|pair| pair[0] <= pair[1]),
        "env_steps go back in metrics.csv: {steps:?}"
    );
    let episodes = |row: &Vec<&str>| row[column("episodes")].parse::<u32>().unwrap();
    let at_checkpoint = rows
        .iter()
        .filter(|row| row[column("env_steps")] == saved_steps.to_string())
        .map(episodes)
        .collect::<Vec<_>>();
    assert!(
        at_checkpoint
            .iter()
            .all(|e| *e == at_checkpoint[0] && *e > 0),
        "{at_checkpoint:?}"
    );
    assert_eq!(first.episodes, at_checkpoint[0], "{first:#?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_killed_learner_loses_at_most_a_second_of_its_status_bag() {
    // Domains are unique within a test binary.
    const DOMAIN: u16 = 21;
    const RATE_HZ: u64 = 20;
    let dir = std::env::temp_dir().join(format!("sac_eo_killed_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run_dir = dir.join("run");
    let mut learner = common::ChildGuard::spawn(
        Command::new(LEARNER)
            .args(["--ros-args", "-p"])
            .arg(format!("run_dir:={}", run_dir.display()))
            .args([
                "-p",
                &format!("domain_id:={DOMAIN}"),
                "-p",
                &format!("status_rate_hz:={RATE_HZ}.0"),
            ]),
    );
    let mut monitor = common::node_on(DOMAIN, "monitor");
    let statuses = monitor
        .subscription::<LearnerStatus>(dds::LEARNER_STATUS)
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut received = 0_u64;
    while received < 3 * RATE_HZ {
        common::take_until(&statuses, deadline).expect("the learner's statuses");
        received += 1;
    }
    learner.0.kill().unwrap();
    learner.0.wait().unwrap();
    let metrics = std::fs::read_to_string(run_dir.join("metrics.csv")).unwrap();
    let rows = metrics.lines().count() as u64 - 1;
    assert!(
        rows >= received,
        "metrics.csv: {rows} rows, {received} received"
    );
    // No metadata.yaml (the writer never finished): the chunks written are readable.
    let bag = bags::Bag::open_with(
        run_dir.join("status"),
        &bags::OpenOptions {
            keep_readable_prefix: true,
        },
    )
    .unwrap();
    let readable = bag.message_count();
    assert!(
        readable + RATE_HZ + 1 >= rows,
        "{readable} statuses readable in the bag, {rows} in metrics.csv: a kill may lose one \
         second's worth ({RATE_HZ})"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_second_learner_on_the_domain_refuses_to_run() {
    // Domains are unique within a test binary.
    const DOMAIN: u16 = 22;
    let dir = std::env::temp_dir().join(format!("sac_eo_two_learners_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let learner = |name: &str| {
        let mut command = Command::new(LEARNER);
        command
            .args(["--ros-args", "-p"])
            .arg(format!("run_dir:={}", dir.join(name).display()))
            .args(["-p", &format!("domain_id:={DOMAIN}")])
            .stderr(std::fs::File::create(dir.join(format!("{name}.log"))).unwrap());
        command
    };
    let started = Instant::now();
    let mut first = common::ChildGuard::spawn(&mut learner("first"));
    let mut monitor = common::node_on(DOMAIN, "monitor");
    let statuses = monitor
        .subscription::<LearnerStatus>(dds::LEARNER_STATUS)
        .unwrap();
    wait_for_status(&statuses, "the first learner's status", |_| true);
    // Past the first one's start-up window, so that it is the one that stays.
    let window = sac_eo_nodes::learner::rivals::STARTUP_WINDOW + Duration::from_secs(1);
    std::thread::sleep(window.saturating_sub(started.elapsed()));

    let mut second = common::ChildGuard::spawn(&mut learner("second"));
    let deadline = Instant::now() + Duration::from_secs(20);
    let spawned = Instant::now();
    let exit = loop {
        if let Some(status) = second.0.try_wait().unwrap() {
            eprintln!("the second learner exited after {:?}", spawned.elapsed());
            break status;
        }
        assert!(
            Instant::now() < deadline,
            "the second learner still runs after 20 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(exit.code(), Some(1));
    let log = std::fs::read_to_string(dir.join("second.log")).unwrap();
    assert!(
        log.contains(&format!(
            "learner: error: another learner is running on DDS domain {DOMAIN}: participant "
        )) && log.contains("publishes on /sac_eo/action"),
        "{log}"
    );
    assert!(
        first.0.try_wait().unwrap().is_none(),
        "the first learner goes on"
    );
    // (The first one names the second in its log when it discovers it before that one left.)
    send_sigterm(&first);
    wait_for_exit(&mut first);
    std::fs::remove_dir_all(&dir).unwrap();
}
