//! Prints a digest of what the learner node's training loop leaves behind, driven without DDS
//! the way the node drives it: two envs stepped in lockstep whose Observations and Transitions
//! go through `learner::Core` (trajectories every E learned steps across envs, evaluation rounds
//! of deterministic episodes that are not learned from, expert trajectories given before the
//! EnvSpec and live expert states), one batched inference per round, the owed updates after it.
//!
//! Per run: FNV-1a 64 of the checkpoint's weights, optimizer and replay files, the evaluation
//! rounds' returns and the last update's diagnostics, then one line over all runs. A change that
//! must keep the node's bits (a refactor of the loop) keeps this digest.
//!
//! Usage: `cargo run -p sac_eo_nodes --example loop_digest` (compare digests within one build
//! profile and on one machine: the kernels follow the detected instruction set).

use std::path::Path;

use anyhow::{Context, Result};
use sac_eo::SacEoConfig;
use sac_eo_msgs::{EnvSpec, ExpertState, Observation, Transition};
use sac_eo_nodes::learner::{self, Core, EvalSchedule};

const EPISODE_STEPS: u32 = 40;

/// A damped 3-D point pushed by a 3-D action towards the origin; reward -|position|. Every
/// third episode ends early (terminal) at step 25.
struct Drift {
    state: [f64; 6],
    steps: u32,
    episode: u32,
    seed: u32,
}

impl Drift {
    fn reset(&mut self) -> Vec<f64> {
        self.episode += 1;
        let e = f64::from(self.episode + 100 * self.seed);
        self.state = [
            (e * 0.37).sin(),
            (e * 0.71).cos(),
            (e * 1.13).sin() * 0.5,
            0.0,
            0.0,
            0.0,
        ];
        self.steps = 0;
        self.state.to_vec()
    }

    /// (next state, reward, terminal, truncated)
    fn step(&mut self, action: &[f64]) -> (Vec<f64>, f64, bool, bool) {
        for (k, &a) in action.iter().enumerate().take(3) {
            let a = a.clamp(-1.0, 1.0);
            self.state[3 + k] = 0.9 * self.state[3 + k] + 0.2 * a;
            self.state[k] = (self.state[k] + 0.1 * self.state[3 + k]).clamp(-2.0, 2.0);
        }
        self.steps += 1;
        let distance = self.state[..3].iter().map(|x| x * x).sum::<f64>().sqrt();
        let terminal = self.episode.is_multiple_of(3) && self.steps == 25;
        (
            self.state.to_vec(),
            -distance,
            terminal,
            self.steps >= EPISODE_STEPS,
        )
    }
}

fn expert_trajectory(index: u32) -> Vec<Vec<f32>> {
    let mut env = Drift {
        state: [0.0; 6],
        steps: 0,
        episode: 1000 + index,
        seed: 0,
    };
    let mut state = env.reset();
    let mut states = vec![state.iter().map(|&x| x as f32).collect()];
    for _ in 0..EPISODE_STEPS {
        let action: Vec<f64> = (0..3)
            .map(|k| (-2.0 * state[k] - 1.5 * state[3 + k]).clamp(-1.0, 1.0))
            .collect();
        state = env.step(&action).0;
        states.push(state.iter().map(|&x| x as f32).collect());
    }
    states
}

fn fnv1a(hash: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *hash ^= b as u64;
        *hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

fn run(name: &str, config_json: &str, envs: u32, steps: u64, dir: &Path) -> Result<u64> {
    let config: SacEoConfig = serde_json::from_str(config_json).context("config")?;
    let mut core = Core::new(
        config.validated()?,
        EvalSchedule {
            interval_steps: 300,
            episodes: 3,
        },
    );
    // Two bag trajectories before the EnvSpec, one live episode after it.
    for index in 0..2 {
        core.add_expert_trajectory(&format!("bag trajectory {index}"), expert_trajectory(index));
    }
    let spec = EnvSpec {
        num_envs: envs,
        observation_size: 6,
        action_size: 3,
        action_low: vec![-2.0, -1.0, 0.0],
        action_high: vec![2.0, 1.0, 1.0],
        episode_length: EPISODE_STEPS,
        ..EnvSpec::default()
    };
    core.check_spec(&spec).map_err(anyhow::Error::msg)?;
    core.start(&spec)?;
    for (step, state) in expert_trajectory(7).into_iter().enumerate() {
        core.add_expert_state(ExpertState {
            episode: 7,
            step: step as u32,
            state: state.iter().map(|&x| f64::from(x)).collect(),
            terminal: step == EPISODE_STEPS as usize,
            ..ExpertState::default()
        });
    }
    let mut worlds: Vec<Drift> = (0..envs)
        .map(|seed| Drift {
            state: [0.0; 6],
            steps: 0,
            episode: 0,
            seed,
        })
        .collect();
    let mut current: Vec<(u32, Vec<f64>)> = Vec::new();
    for (env_id, world) in worlds.iter_mut().enumerate() {
        let observation = world.reset();
        core.begin_episode(&Observation {
            env_id: env_id as u32,
            episode: world.episode,
            observation: observation.clone(),
            ..Observation::default()
        });
        current.push((world.episode, observation));
    }
    let mut hash = FNV_OFFSET;
    let mut phases = String::new();
    while core.learned_steps() < steps || core.evaluation_pending() {
        let actions = core.act(|_| Some(spec.clone()))?;
        for action in actions {
            let env = action.env_id as usize;
            let world = &mut worlds[env];
            let (next, reward, terminal, truncated) = world.step(&action.action);
            let transition = Transition {
                env_id: action.env_id,
                episode: action.episode,
                step: action.step,
                observation: current[env].1.clone(),
                action: action.action.clone(),
                reward,
                next_observation: next.clone(),
                terminal,
                truncated,
                ..Transition::default()
            };
            let recorded = core.record(&transition, &spec);
            fnv1a(&mut hash, format!("{recorded:?}").as_bytes());
            current[env].1 = next;
            if terminal || truncated {
                let observation = world.reset();
                core.begin_episode(&Observation {
                    env_id: action.env_id,
                    episode: world.episode,
                    observation: observation.clone(),
                    ..Observation::default()
                });
                current[env] = (world.episode, observation);
                phases.push_str(core.phase());
                for round in core.take_evaluations() {
                    for x in round.returns.iter().chain([
                        &round.eps_k,
                        &round.delta_max,
                        &round.reference_disagreement,
                        &round.expert_disagreement,
                        &round.critic_agreement,
                    ]) {
                        fnv1a(&mut hash, &x.to_bits().to_le_bytes());
                    }
                    fnv1a(&mut hash, &round.env_steps.to_le_bytes());
                    fnv1a(&mut hash, &round.updates.to_le_bytes());
                }
            }
        }
        while core.pending_updates() > 0 {
            core.update_once();
        }
    }
    fnv1a(&mut hash, phases.as_bytes());
    let status = core.fill(sac_eo_msgs::LearnerStatus::default());
    for x in [
        status.eps_k,
        status.delta_max,
        status.alpha,
        status.critic_loss,
        status.actor_loss,
        status.model_loss,
        status.last_eval_return,
    ] {
        fnv1a(&mut hash, &x.to_bits().to_le_bytes());
    }
    fnv1a(&mut hash, &status.updates.to_le_bytes());
    fnv1a(&mut hash, &status.expert_states.to_le_bytes());
    let out = dir.join(name);
    core.save(&out, true)?.context("an agent")?;
    for file in [
        "weights.safetensors",
        "optimizer.safetensors",
        "replay.safetensors",
    ] {
        let bytes = std::fs::read(out.join(file)).with_context(|| format!("{name}: {file}"))?;
        fnv1a(&mut hash, &bytes);
    }
    println!(
        "{name:<12} envs {envs}  learned {:>5}  updates {:>5}  eps_k {:.6}  digest {hash:016x}",
        core.learned_steps(),
        status.updates,
        status.eps_k
    );
    Ok(hash)
}

fn main() -> Result<()> {
    let dir = std::env::temp_dir().join(format!("sac_eo_loop_digest_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let small = r#""hidden": 64, "batch_size": 64, "expert_batch_size": 32, "model_batch_size": 64,
        "replay_capacity": 5000, "model_buffer_capacity": 1000, "learning_starts": 200,
        "model_epochs": 2, "seed": 7, "threads": 1"#;
    let runs = [
        (
            "scale_free_1",
            format!(r#"{{{small}, "rule": "scale_free", "actors": "one"}}"#),
            1,
            700,
        ),
        (
            "two_actors_3",
            format!(r#"{{{small}, "rule": "scale_free"}}"#),
            3,
            900,
        ),
        (
            "paper_2",
            format!(r#"{{{small}, "rule": "paper", "beta": 50}}"#),
            2,
            800,
        ),
    ];
    let mut total = FNV_OFFSET;
    for (name, config, envs, steps) in runs {
        let hash = run(name, &config, envs, steps, &dir)?;
        fnv1a(&mut total, &hash.to_le_bytes());
    }
    std::fs::remove_dir_all(&dir).ok();
    // The node's own name for the loop, so that a renamed type is noticed here.
    let _ = learner::Recorded::Dropped;
    println!("loop digest {total:016x}");
    Ok(())
}
