//! A scripted learner stand-in for testing bridges over real DDS.
//!
//! Waits for the EnvSpec, prints one JSON line per message received and per action sent, answers
//! every Observation and every Transition that neither ends nor cuts the episode with a
//! deterministic probe action, and exits 0 after N transitions (non-zero on timeout).
//!
//! Nothing is answered before the Action writer matched a reader. Messages that arrive before the
//! first EnvSpec (topics are not ordered among each other) are held back and handled, printed
//! first, right after it: the first line is always the EnvSpec.

use std::collections::BTreeMap;
use std::io::Write;
use std::net::IpAddr;
use std::pin::pin;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use clap::Parser;
use futures::{FutureExt, StreamExt};
use ros2_client::Publisher;
use sac_eo_msgs::{Action, EnvSpec, Header, Observation, Transition};
use sac_eo_nodes::dds::{self, DdsNode, DdsOptions};
use serde::Serialize;

/// After the last action: time for the reliable writer to deliver it before the process leaves.
const LINGER: Duration = Duration::from_millis(500);

#[derive(Parser)]
#[command(
    about = "Scripted DDS peer of the bridge: prints what it receives, answers probe actions"
)]
struct Args {
    /// Exit 0 after this many transitions were received.
    #[arg(long)]
    transitions: u64,
    /// DDS domain id (default: ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    domain_id: Option<u16>,
    /// Give up (exit non-zero) this many seconds after start.
    #[arg(long, default_value_t = 60.0)]
    timeout_s: f64,
    /// Interface addresses DDS may use, comma separated (default: SAC_EO_DDS_NETWORKS, else 127.0.0.1).
    #[arg(long, value_delimiter = ',')]
    network: Option<Vec<IpAddr>>,
}

#[derive(Serialize)]
struct Received<'a, M> {
    topic: &'a str,
    msg: &'a M,
}

#[derive(Serialize)]
struct Sent<'a> {
    topic: &'a str,
    sent: &'a Action,
}

fn print_line(line: &impl Serialize) -> Result<()> {
    let mut stdout = std::io::stdout().lock();
    serde_json::to_writer(&mut stdout, line).context("cannot encode a JSON line")?;
    stdout.write_all(b"\n").context("cannot write to stdout")?;
    stdout.flush().context("cannot flush stdout")
}

/// action[i] = low[i] + (high[i] - low[i]) * (0.5 + 0.4 * sin(0.37 * step + 1.3 * i + env_id)).
fn probe_action(spec: &EnvSpec, env_id: u32, step: u32) -> Vec<f64> {
    spec.action_low
        .iter()
        .zip(&spec.action_high)
        .enumerate()
        .map(|(index, (low, high))| {
            let phase = 0.37 * f64::from(step) + 1.3 * index as f64 + f64::from(env_id);
            low + (high - low) * (0.5 + 0.4 * phase.sin())
        })
        .collect()
}

fn check_spec(spec: &EnvSpec) -> Result<()> {
    let size = spec.action_size as usize;
    if spec.action_low.len() != size || spec.action_high.len() != size {
        bail!(
            "EnvSpec of bridge {:?} is inconsistent: action_size {} but {} action_low and {} action_high values",
            spec.bridge_id,
            spec.action_size,
            spec.action_low.len(),
            spec.action_high.len()
        );
    }
    Ok(())
}

/// A state the bridge waits in: (env_id, episode, step).
type State = (u32, u32, u32);

enum StepMessage {
    Observation(Observation),
    Transition(Transition),
}

struct Peer {
    /// Latest spec of each bridge, by bridge id.
    specs: BTreeMap<String, EnvSpec>,
    /// Messages received before the first spec, in arrival order.
    held_back: Vec<StepMessage>,
    transitions_received: u64,
    publisher: Publisher<Action>,
}

impl Peer {
    fn spec_of(&self, env_id: u32) -> Option<&EnvSpec> {
        self.specs.values().find(|spec| {
            env_id >= spec.first_env_id
                && u64::from(env_id) < u64::from(spec.first_env_id) + u64::from(spec.num_envs)
        })
    }

    fn add_spec(&mut self, spec: EnvSpec) -> Result<()> {
        print_line(&Received {
            topic: dds::ENV_SPEC.name,
            msg: &spec,
        })?;
        check_spec(&spec)?;
        self.specs.insert(spec.bridge_id.clone(), spec);
        for message in std::mem::take(&mut self.held_back) {
            self.handle(message)?;
        }
        Ok(())
    }

    fn handle(&mut self, message: StepMessage) -> Result<()> {
        if self.specs.is_empty() {
            self.held_back.push(message);
            return Ok(());
        }
        match message {
            StepMessage::Observation(observation) => {
                print_line(&Received {
                    topic: dds::OBSERVATION.name,
                    msg: &observation,
                })?;
                self.answer((observation.env_id, observation.episode, 0))
            }
            StepMessage::Transition(transition) => {
                print_line(&Received {
                    topic: dds::TRANSITION.name,
                    msg: &transition,
                })?;
                self.transitions_received += 1;
                if transition.terminal || transition.truncated {
                    return Ok(());
                }
                let next_step = transition.step.checked_add(1).with_context(|| {
                    format!(
                        "transition step {} of env {} overflows",
                        transition.step, transition.env_id
                    )
                })?;
                self.answer((transition.env_id, transition.episode, next_step))
            }
        }
    }

    fn answer(&mut self, state: State) -> Result<()> {
        let (env_id, episode, step) = state;
        let Some(spec) = self.spec_of(env_id) else {
            eprintln!("wire_peer: no EnvSpec covers env {env_id}: not answered");
            return Ok(());
        };
        let action = Action {
            header: Header::now(),
            env_id,
            episode,
            step,
            action: probe_action(spec, env_id, step),
        };
        self.publisher
            .publish(action.clone())
            .map_err(|error| anyhow::anyhow!("cannot publish on {}: {error}", dds::ACTION.name))?;
        print_line(&Sent {
            topic: dds::ACTION.name,
            sent: &action,
        })
    }
}

fn main() -> std::process::ExitCode {
    sac_eo_nodes::exit_with("wire_peer", run())
}

fn run() -> Result<()> {
    sac_eo_nodes::init_logging();
    let args = Args::parse();
    if !(args.timeout_s.is_finite() && args.timeout_s > 0.0) {
        bail!(
            "--timeout-s must be a positive number of seconds, got {}",
            args.timeout_s
        );
    }
    let timeout = Duration::from_secs_f64(args.timeout_s);
    let options = DdsOptions::from_env_with(args.domain_id, args.network)?;
    let mut node = DdsNode::new(&options, "/", "wire_peer")?;
    let specs = node.subscription::<EnvSpec>(dds::ENV_SPEC)?;
    let observations = node.subscription::<Observation>(dds::OBSERVATION)?;
    let transitions = node.subscription::<Transition>(dds::TRANSITION)?;
    let mut peer = Peer {
        specs: BTreeMap::new(),
        held_back: Vec::new(),
        transitions_received: 0,
        publisher: node.publisher::<Action>(dds::ACTION)?,
    };

    let deadline = Instant::now() + timeout;
    smol::block_on(async {
        let mut timer = FutureExt::fuse(smol::Timer::at(deadline));
        // The bridge publishes its first Observations once it has matched our writer; our writer
        // matches its reader independently, possibly later, and an action published before that
        // is lost. What arrives meanwhile waits in the readers' histories.
        let reader_matched = {
            let mut matched = pin!(FutureExt::fuse(
                peer.publisher.wait_for_subscription(node.node())
            ));
            futures::select! {
                () = matched => true,
                _ = timer => false,
            }
        };
        if !reader_matched {
            return Ok(());
        }
        let mut spec_stream = pin!(specs.async_stream());
        let mut observation_stream = pin!(observations.async_stream());
        let mut transition_stream = pin!(transitions.async_stream());
        while peer.transitions_received < args.transitions {
            futures::select! {
                sample = spec_stream.select_next_some() => {
                    let (spec, _) = sample.context("cannot read an EnvSpec")?;
                    peer.add_spec(spec)?;
                }
                sample = observation_stream.select_next_some() => {
                    let (observation, _) = sample.context("cannot read an Observation")?;
                    peer.handle(StepMessage::Observation(observation))?;
                }
                sample = transition_stream.select_next_some() => {
                    let (transition, _) = sample.context("cannot read a Transition")?;
                    peer.handle(StepMessage::Transition(transition))?;
                }
                _ = timer => break,
            }
        }
        Ok::<(), anyhow::Error>(())
    })?;
    let received = peer.transitions_received;
    if received < args.transitions {
        bail!(
            "timed out after {} s on domain {}: received {received} of {} transitions ({})",
            args.timeout_s,
            options.domain_id,
            args.transitions,
            if peer.specs.is_empty() {
                "no EnvSpec seen".to_owned()
            } else {
                format!(
                    "EnvSpec from bridges {:?}",
                    peer.specs.keys().collect::<Vec<_>>()
                )
            }
        );
    }
    std::thread::sleep(LINGER);
    Ok(())
}
