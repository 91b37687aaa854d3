//! The learner node: reads the EnvSpec, checks every Observation and Transition, answers the
//! waiting envs with one batched inference of the `sac_eo` core, stores each accepted transition
//! and runs `updates_per_step` SAC-EO updates per environment step, publishes the status, and
//! writes a checkpoint on SIGINT/SIGTERM.
//!
//! `learner --ros-args --params-file params.yaml -p status_rate_hz:=5 -r __node:=learner`

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context as _, Result};
use clap::Parser;
use ros2_client::error::WriteError;
use sac_eo_msgs::{Action, EnvSpec, ExpertState, Observation, Transition};
use sac_eo_nodes::dds::{self, DdsNode};
use sac_eo_nodes::inputs::{InputValidator, Participant, RejectLog};
use sac_eo_nodes::learner::early_inputs::AwaitingSpec;
use sac_eo_nodes::learner::publishing::{progress_bar, ActionReaderMatch, BlockedWrites, Status};
use sac_eo_nodes::learner::rivals::{OtherLearners, Verdict};
use sac_eo_nodes::learner::{
    self, last_evaluated, LearnerParams, RunDir, StatusTracker, NODE_NAME,
};
use sac_eo_nodes::live_expert::{LiveAssembly, LiveExpertInput};
use sac_eo_nodes::ros_args::RosArgs;

/// How long the loop sleeps when no input is waiting.
const IDLE: Duration = Duration::from_millis(1);
/// After the final status: time for the reliable writer to deliver it before the process leaves.
const LINGER: Duration = Duration::from_millis(300);

#[derive(Parser)]
#[command(about = "SAC-EO learner node (ROS arguments after --ros-args)")]
struct Cli {
    /// Continue the run in this run directory: its params.yaml first (the command line's
    /// parameters override it), its checkpoint, its metrics.
    #[arg(long, value_name = "RUN_DIR")]
    resume: Option<PathBuf>,
}

fn default_run_dir() -> PathBuf {
    let seconds = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |since| since.as_secs());
    PathBuf::from("runs").join(format!("learner-{seconds}-{}", std::process::id()))
}

fn main() -> std::process::ExitCode {
    sac_eo_nodes::exit_with("learner", run())
}

fn run() -> Result<()> {
    sac_eo_nodes::init_logging();
    let mut ros_args = RosArgs::from_env()?;
    let cli = Cli::parse_from(&ros_args.app_args);
    if let Some(run_dir) = &cli.resume {
        let previous = run_dir.join("params.yaml");
        if !previous.is_file() {
            bail!(
                "--resume {}: no params.yaml there, not a run directory",
                run_dir.display()
            );
        }
        ros_args.params_files.insert(0, previous);
    }
    let parameters = ros_args.load_parameters(NODE_NAME)?;
    let default_run_dir = cli.resume.clone().unwrap_or_else(default_run_dir);
    let params = LearnerParams::from_parameters(&parameters, default_run_dir)?;
    if let Some(run_dir) = &cli.resume {
        if params.run_dir != *run_dir {
            bail!(
                "--resume {} but run_dir is {}: a resumed run stays in its directory",
                run_dir.display(),
                params.run_dir.display()
            );
        }
    }
    let node_name = ros_args.node_name_or(NODE_NAME);
    let topic = |spec: dds::TopicSpec| ros_args.remap_topic(&node_name, spec.name);

    let stop = Arc::new(AtomicBool::new(false));
    let handler_flag = stop.clone();
    ctrlc::set_handler(move || handler_flag.store(true, Ordering::Relaxed))
        .context("cannot install the SIGINT/SIGTERM handler")?;

    let resumed = cli
        .resume
        .as_ref()
        .map(|run_dir| {
            let checkpoint = run_dir.join("checkpoint");
            let mut agent = sac_eo::SacEo::load(&checkpoint)
                .with_context(|| format!("cannot resume from {}", checkpoint.display()))?;
            // The parameters (params.yaml and the command line's overrides) must describe the
            // agent that continues: an override it cannot take is an error, never ignored.
            agent.continue_with(params.sac.clone()).with_context(|| {
                format!(
                    "--resume {}: a sac.* parameter differs from its checkpoint",
                    run_dir.display()
                )
            })?;
            anyhow::Ok(agent)
        })
        .transpose()?;
    // A live mapping is checked before the run directory exists.
    let mut live_expert = params
        .expert_live_mapping
        .as_ref()
        .map(|path| {
            LiveAssembly::from_file(path)
                .map(|assembly| LiveExpertInput::new(assembly, params.expert_msg_path.clone()))
                .context("parameter expert_live_mapping")
        })
        .transpose()?;
    let run = RunDir::create(
        &params,
        resumed.as_ref().map(|agent| agent.counters().env_steps),
    )?;
    let continued = run.continued;
    let mut node = DdsNode::new(&params.dds_options()?, &ros_args.namespace(), &node_name)?;
    let specs = node.subscription_named::<EnvSpec>(&topic(dds::ENV_SPEC), dds::ENV_SPEC)?;
    let observations =
        node.subscription_named::<Observation>(&topic(dds::OBSERVATION), dds::OBSERVATION)?;
    let transitions =
        node.subscription_named::<Transition>(&topic(dds::TRANSITION), dds::TRANSITION)?;
    let mut status = Status {
        publisher: node.publisher_named(&topic(dds::LEARNER_STATUS), dds::LEARNER_STATUS)?,
        run,
        progress: progress_bar(),
        last_progress_log: None,
        run_failed: false,
        blocked: BlockedWrites::default(),
    };
    eprintln!(
        "learner: node {}{node_name} on domain {}, run directory {}",
        if ros_args.namespace() == "/" {
            "/".to_owned()
        } else {
            format!("{}/", ros_args.namespace())
        },
        node.options().domain_id,
        params.run_dir.display()
    );

    let expert_states = params
        .expert_topic
        .then(|| {
            node.subscription_named::<ExpertState>(&topic(dds::EXPERT_STATE), dds::EXPERT_STATE)
        })
        .transpose()?;
    let action_topic = topic(dds::ACTION);
    let actions = node.publisher_named::<Action>(&action_topic, dds::ACTION)?;
    let mut action_reader = ActionReaderMatch::new(action_topic.clone());
    let mut actions_blocked = BlockedWrites::default();
    // The parameters were validated once, in LearnerParams; the loop takes the config over.
    let mut core = learner::Core::new(params.sac, params.evaluation);
    let mut tracker = StatusTracker::new(Instant::now());
    // A checkpoint holds D^e: reading the bag again would add every trajectory a second time.
    let mut expert_bag = params.expert_bag.as_ref();
    if let Some(agent) = resumed {
        let expert_states = agent.diagnostics().expert_states;
        eprintln!(
            "learner: resumed after {} steps and {} updates, {expert_states} expert states",
            agent.counters().env_steps,
            agent.counters().updates
        );
        if expert_states > 0 && expert_bag.take().is_some() {
            eprintln!(
                "learner: the expert states come from the checkpoint; expert_bag is not read again"
            );
        }
        tracker.continue_from(agent.counters().env_steps, continued.episodes);
        core.count_dropped_expert_states(continued.dropped_expert_states);
        core.resume(agent, last_evaluated(&params.run_dir)?);
    }
    if let Some((bag, mapping)) = expert_bag {
        let states = bags::load_expert_states_with(bag, mapping, &params.expert_msg_path)
            .with_context(|| {
                format!(
                    "cannot read expert states from {} with {}",
                    bag.display(),
                    mapping.display()
                )
            })?;
        let trajectories: Vec<Vec<Vec<f32>>> =
            states.trajectories.iter().map(|t| t.states_f32()).collect();
        eprintln!(
            "learner: {} expert trajectories ({} states) from {}",
            trajectories.len(),
            trajectories.iter().map(Vec::len).sum::<usize>(),
            bag.display()
        );
        for (index, trajectory) in trajectories.into_iter().enumerate() {
            core.add_expert_trajectory(
                &format!("{} trajectory {index}", bag.display()),
                trajectory,
            );
        }
    }

    let period = Duration::from_secs_f64(1.0 / params.status_rate_hz);
    let mut inputs = InputValidator::default();
    inputs.continue_counting(continued.dropped);
    let mut reject_log = RejectLog::default();
    let mut early_transitions = AwaitingSpec::default();
    let mut early_observations = AwaitingSpec::default();
    let mut next_status = Instant::now();
    // A run that reached its step budget still completes the evaluation round due then.
    let finished = |tracker: &StatusTracker, core: &learner::Core| {
        params.max_env_steps > 0
            && tracker.env_steps() >= params.max_env_steps
            && !core.evaluation_pending()
    };
    let checkpoint_dir = params.run_dir.join("checkpoint");
    let mut next_checkpoint = match params.checkpoint_interval_steps {
        0 => u64::MAX,
        interval => (core.learned_steps() / interval + 1) * interval,
    };
    let mut other_learners = OtherLearners::new(Instant::now());
    while !stop.load(Ordering::Relaxed) && !finished(&tracker, &core) {
        let mut idle = true;
        if other_learners.due(Instant::now()) {
            let others = node.other_writers(&action_topic);
            let domain_id = node.options().domain_id;
            match other_learners.check(&others, &action_topic, domain_id, Instant::now()) {
                Verdict::Alone => {}
                Verdict::Refuse(reason) => bail!("{reason}"),
                Verdict::Newcomer(report) => tracing::warn!("{report}"),
            }
        }
        while let Some((spec, info)) = specs.take().context("cannot read an EnvSpec")? {
            idle = false;
            let accepted = core
                .check_spec(&spec)
                .and_then(|()| inputs.add_spec(spec.clone(), Participant::of(&info)));
            match accepted.and_then(|()| core.start(&spec).map_err(|error| format!("{error:#}"))) {
                Ok(()) => tracker.set_phase(core.phase()),
                Err(problem) => tracing::warn!("{problem}"),
            }
        }
        if let Some(expert_states) = &expert_states {
            while let Some((state, _)) =
                expert_states.take().context("cannot read an ExpertState")?
            {
                idle = false;
                core.add_expert_state(state);
            }
        }
        if let Some(live) = &mut live_expert {
            let (trajectories, arrived) = live.poll(&node)?;
            idle &= !arrived;
            core.count_dropped_expert_states(live.assembly.take_dropped());
            for (source, trajectory) in trajectories {
                core.add_expert_trajectory(&source, trajectory);
            }
        }
        // Transitions first: an episode's last one is published before the next Observation.
        let now = Instant::now();
        let owned = |env_id: u32| inputs.spec_of(env_id).is_some();
        let mut arrived =
            early_transitions.release(|(t, _): &(Transition, _)| owned(t.env_id), now);
        while let Some((transition, info)) =
            transitions.take().context("cannot read a Transition")?
        {
            idle = false;
            let env_id = transition.env_id;
            let input = (transition, Participant::of(&info));
            arrived.extend(early_transitions.hold(owned(env_id), input, now));
        }
        for (transition, from) in arrived {
            match inputs.check_transition(&transition, from) {
                Ok(()) => {
                    let spec = inputs
                        .spec_of(transition.env_id)
                        .expect("accepted, so owned");
                    let ended = match core.record(&transition, spec) {
                        learner::Recorded::Learned => tracker.record(&transition),
                        learner::Recorded::Evaluated { episode_ended } => episode_ended,
                        learner::Recorded::Dropped => false,
                    };
                    if ended {
                        for round in core.take_evaluations() {
                            status.run.record_evaluation(&round)?;
                        }
                        tracker.set_phase(core.phase());
                        status
                            .publish(core.fill(tracker.status(Instant::now(), inputs.dropped())))?;
                        // At an episode's end the bridge resets: a checkpoint's seconds there
                        // cost no action timeout.
                        if core.learned_steps() >= next_checkpoint {
                            core.save(&checkpoint_dir, params.checkpoint_with_replay)?;
                            let interval = params.checkpoint_interval_steps;
                            next_checkpoint = (core.learned_steps() / interval + 1) * interval;
                        }
                    }
                }
                Err(rejected) => {
                    if let Some(line) = reject_log.line(&rejected, Instant::now()) {
                        tracing::warn!("{line}");
                    }
                }
            }
        }
        let owned = |env_id: u32| inputs.spec_of(env_id).is_some();
        let mut arrived =
            early_observations.release(|(o, _): &(Observation, _)| owned(o.env_id), now);
        // A bridge publishes its Observations once it has matched our Action writer, which may
        // match its reader a moment later (discovery runs both ways independently): an answer
        // sent before that is lost and costs an action timeout. Until some reader matched, the
        // Observations wait in the reader's history. (A second bridge joining later is not
        // covered: its first action can still be lost to that race, and its timeout covers it.)
        if action_reader.matched(node.node(), &actions, now) {
            while let Some((observation, info)) =
                observations.take().context("cannot read an Observation")?
            {
                idle = false;
                let env_id = observation.env_id;
                let input = (observation, Participant::of(&info));
                arrived.extend(early_observations.hold(owned(env_id), input, now));
            }
        }
        for (observation, from) in arrived {
            match inputs.check_observation(&observation, from) {
                Ok(()) => core.begin_episode(&observation),
                Err(rejected) => {
                    if let Some(line) = reject_log.line(&rejected, Instant::now()) {
                        tracing::warn!("{line}");
                    }
                }
            }
        }
        for action in core.act(|env_id| inputs.spec_of(env_id).cloned())? {
            match actions.publish(action) {
                Ok(()) => {}
                // A matched bridge that stopped acknowledging (a cut link) fills the send window:
                // that action is lost, the bridge's timeout fallback covers it, the others go on.
                Err(WriteError::WouldBlock { .. }) => actions_blocked.hit(dds::ACTION.name),
                Err(error) => bail!("cannot publish on {}: {error}", dds::ACTION.name),
            }
        }
        // One update per accepted step (x updates_per_step inside the core), checking for a
        // stop request between updates so that Ctrl-C finishes the current one only.
        while core.pending_updates() > 0 && !stop.load(Ordering::Relaxed) {
            idle = false;
            core.update_once();
            if Instant::now() >= next_status {
                break;
            }
        }
        let now = Instant::now();
        if now >= next_status {
            tracker.set_phase(core.phase());
            status.publish(core.fill(tracker.status(now, inputs.dropped())))?;
            next_status = now + period;
        }
        if idle {
            std::thread::sleep(IDLE);
        }
    }
    tracker.set_phase("stopped");
    for line in reject_log.finish() {
        tracing::warn!("{line}");
    }
    for (episode, states) in core.incomplete_expert_episodes() {
        tracing::warn!(
            "{} expert episode {episode}: {states} states and no terminal state, so not in D^e",
            dds::EXPERT_STATE.name
        );
    }
    if let Some(live) = &live_expert {
        if live.assembly.open_states() > 0 {
            tracing::warn!(
                "live expert input {}: a trajectory of {} states had not ended, so not in D^e",
                live.assembly.path().display(),
                live.assembly.open_states()
            );
        }
    }
    status.publish(core.fill(tracker.status(Instant::now(), inputs.dropped())))?;
    if let Some(progress) = status.progress.take() {
        progress.finish();
    }
    // The run directory first: it is quick, and complete even if the checkpoint is cut short.
    let final_status = status.run.finish()?;
    if let Some(saved) = core.save(&checkpoint_dir, params.checkpoint_with_replay)? {
        eprintln!("learner: checkpoint in {}", saved.display());
    }
    std::thread::sleep(LINGER);
    eprintln!("learner: stopped");
    // The last stdout line: the final status as JSON, for scripts (the demo prints its summary).
    if let Some(final_status) = final_status {
        println!("{final_status}");
    }
    Ok(())
}
