//! Closed-loop step-protocol benchmark over real DDS between two processes: this process plays
//! the bridge (Transition out), a child copy of it plays the learner (Action back, no learning).
//! Prints round trips per second and round-trip-time percentiles.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use clap::Parser;
use sac_eo_msgs::{Action, EnvSpec, Header, Transition};
use sac_eo_nodes::dds::{self, DdsNode, DdsOptions};

#[derive(Parser)]
#[command(
    about = "Round trips of the step protocol over DDS (bridge here, answering peer in a child process)"
)]
struct Args {
    /// Seconds to measure (after a 1 s warm-up).
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Observation size (a transition carries it twice).
    #[arg(long, default_value_t = 24)]
    observation_size: usize,
    #[arg(long, default_value_t = 6)]
    action_size: usize,
    /// DDS domain id (default: ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    domain_id: Option<u16>,
    /// Internal: run as the answering peer.
    #[arg(long, hide = true)]
    answer: bool,
}

fn answer(options: &DdsOptions) -> Result<()> {
    let mut node = DdsNode::new(options, "/", "bench_learner")?;
    let transitions = node.subscription::<Transition>(dds::TRANSITION)?;
    let actions = node.publisher::<Action>(dds::ACTION)?;
    let specs = node.subscription::<EnvSpec>(dds::ENV_SPEC)?;
    smol::block_on(async {
        use futures::StreamExt;
        let mut stream = std::pin::pin!(transitions.async_stream());
        let mut spec_stream = std::pin::pin!(specs.async_stream());
        let spec = spec_stream.next().await.context("EnvSpec stream ended")??.0;
        while let Some(sample) = stream.next().await {
            let (transition, _) = sample?;
            if transition.truncated {
                return Ok(());
            }
            let action = Action {
                header: Header::now(),
                env_id: transition.env_id,
                episode: transition.episode,
                step: transition.step + 1,
                action: spec.action_low.clone(),
            };
            actions
                .publish(action)
                .map_err(|error| anyhow::anyhow!("publish: {error}"))?;
        }
        Ok(())
    })
}

fn percentile(sorted: &[Duration], fraction: f64) -> Duration {
    sorted[((sorted.len() - 1) as f64 * fraction).round() as usize]
}

fn main() -> std::process::ExitCode {
    sac_eo_nodes::exit_with("dds_bench", run())
}

fn run() -> Result<()> {
    sac_eo_nodes::init_logging();
    let args = Args::parse();
    let options = DdsOptions::from_env_with(args.domain_id, None)?;
    if args.answer {
        return answer(&options);
    }
    let mut child = Command::new(std::env::current_exe()?)
        .arg("--answer")
        .args(["--domain-id", &options.domain_id.to_string()])
        .stdin(Stdio::null())
        .spawn()
        .context("cannot start the answering peer")?;
    let mut node = DdsNode::new(&options, "/", "bench_bridge")?;
    let specs = node.publisher::<EnvSpec>(dds::ENV_SPEC)?;
    let transitions = node.publisher::<Transition>(dds::TRANSITION)?;
    let actions = node.subscription::<Action>(dds::ACTION)?;
    specs
        .publish(EnvSpec {
            header: Header::now(),
            bridge_id: "bench".into(),
            num_envs: 1,
            observation_size: args.observation_size as u32,
            action_size: args.action_size as u32,
            action_low: vec![-1.0; args.action_size],
            action_high: vec![1.0; args.action_size],
            ..EnvSpec::default()
        })
        .map_err(|error| anyhow::anyhow!("publish: {error}"))?;
    smol::block_on(async {
        transitions.wait_for_subscription(node.node()).await;
        actions.wait_for_publisher(node.node()).await;
    });
    // The peer's EnvSpec reader may match a moment after its transition reader.
    std::thread::sleep(Duration::from_millis(500));

    let observation = vec![0.5; args.observation_size];
    let mut step = 0_u32;
    let mut round_trips = Vec::new();
    let warm_up_end = Instant::now() + Duration::from_secs(1);
    let mut measure_start = None;
    let end = warm_up_end + Duration::from_secs_f64(args.seconds);
    let send = |step: u32, truncated: bool| {
        transitions
            .publish(Transition {
                header: Header::now(),
                env_id: 0,
                episode: 0,
                step,
                observation: observation.clone(),
                action: vec![0.0; args.action_size],
                reward: 1.0,
                next_observation: observation.clone(),
                terminal: false,
                truncated,
                fallback_action: false,
            })
            .map_err(|error| anyhow::anyhow!("cannot publish step {step}: {error}"))
    };
    loop {
        let sent = Instant::now();
        if sent >= end {
            break;
        }
        send(step, false)?;
        let reply_deadline = sent + Duration::from_secs(5);
        loop {
            match actions.take()? {
                Some((action, _)) if action.step == step + 1 => break,
                Some(_) => continue,
                None if Instant::now() > reply_deadline => {
                    bail!("no action for step {step} within 5 s")
                }
                None => std::hint::spin_loop(),
            }
        }
        let now = Instant::now();
        if now >= warm_up_end {
            measure_start.get_or_insert(sent);
            round_trips.push(now - sent);
        }
        step += 1;
    }
    let _ = send(step, true);
    let measured = measure_start.map_or(Duration::ZERO, |start| start.elapsed());
    let _ = child.wait();
    round_trips.sort();
    if round_trips.is_empty() {
        bail!("no round trip measured");
    }
    println!("| observation | action | round trips | per second | RTT p50 | RTT p99 | RTT max |");
    println!("|---|---|---|---|---|---|---|");
    println!(
        "| {} | {} | {} | {:.0} | {:.0} us | {:.0} us | {:.0} us |",
        args.observation_size,
        args.action_size,
        round_trips.len(),
        round_trips.len() as f64 / measured.as_secs_f64(),
        percentile(&round_trips, 0.5).as_secs_f64() * 1e6,
        percentile(&round_trips, 0.99).as_secs_f64() * 1e6,
        round_trips.last().unwrap().as_secs_f64() * 1e6,
    );
    Ok(())
}
