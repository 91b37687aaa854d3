//! Prints a digest of the state that training leaves behind, so a change that must not change
//! the numbers (a refactor, a faster kernel) can be shown to give the same bits before and after.
//!
//! Runs a few fixed trainings (both rules with expert states, the scale-free rule with one
//! actor and with two, the paper's network sizes on two threads, plain SAC) on a small
//! deterministic environment, saves each agent's checkpoint with its replay buffers and prints, per run, FNV-1a 64 of the weights, optimizer and replay
//! files plus the bits of the last update's diagnostics, then one line over all runs.
//! `state.json` is left out on purpose: it holds the configuration, which grows fields.
//!
//! Usage: `cargo run -p sac_eo --example update_digest` (compare digests within one build
//! profile and on one machine: the kernels follow the detected instruction set).

use std::path::Path;

use anyhow::{Context, Result};
use sac_eo::env::{Environment, Step};
use sac_eo::{SacEo, SacEoConfig};

const EPISODE_STEPS: usize = 40;

/// A damped 3-D point pushed by a 3-D action towards the origin; reward -|position|.
struct Drift {
    state: [f32; 6],
    steps: usize,
    episode: u32,
}

impl Drift {
    fn new() -> Self {
        Drift {
            state: [0.0; 6],
            steps: 0,
            episode: 0,
        }
    }
}

impl Environment for Drift {
    fn observation_dim(&self) -> usize {
        6
    }
    fn action_dim(&self) -> usize {
        3
    }
    fn episode_length(&self) -> usize {
        EPISODE_STEPS
    }
    fn reset(&mut self) -> Vec<f32> {
        self.episode += 1;
        let e = self.episode as f32;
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
    fn step(&mut self, action: &[f32]) -> Step {
        for (k, &a) in action.iter().enumerate().take(3) {
            let a = a.clamp(-1.0, 1.0);
            self.state[3 + k] = 0.9 * self.state[3 + k] + 0.2 * a;
            self.state[k] = (self.state[k] + 0.1 * self.state[3 + k]).clamp(-2.0, 2.0);
        }
        self.steps += 1;
        let distance = self.state[..3].iter().map(|x| x * x).sum::<f32>().sqrt();
        Step {
            observation: self.state.to_vec(),
            reward: -distance,
            terminal: false,
            truncated: self.steps >= EPISODE_STEPS,
        }
    }
}

/// Expert trajectories (states only) of a PD controller on [`Drift`].
fn expert_trajectories(count: usize) -> Vec<Vec<Vec<f32>>> {
    let mut env = Drift::new();
    env.episode = 1000;
    (0..count)
        .map(|_| {
            let mut state = env.reset();
            let mut states = vec![state.clone()];
            for _ in 0..EPISODE_STEPS {
                let action: Vec<f32> = (0..3)
                    .map(|k| (-2.0 * state[k] - 1.5 * state[3 + k]).clamp(-1.0, 1.0))
                    .collect();
                state = env.step(&action).observation;
                states.push(state.clone());
            }
            states
        })
        .collect()
}

fn fnv1a(hash: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *hash ^= b as u64;
        *hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

fn run(name: &str, config_json: &str, steps: u64, expert: bool, dir: &Path) -> Result<u64> {
    let config: SacEoConfig = serde_json::from_str(config_json).context("config")?;
    let mut env = Drift::new();
    let mut agent = SacEo::new(config, env.observation_dim(), env.action_dim())?;
    if expert {
        agent.set_expert_trajectories(&expert_trajectories(4))?;
    }
    sac_eo::env::train(&mut agent, &mut env, steps, |_, _| true)?;
    let out = dir.join(name);
    agent.save(&out, true)?;

    let mut hash = FNV_OFFSET;
    for file in [
        "weights.safetensors",
        "optimizer.safetensors",
        "replay.safetensors",
    ] {
        let bytes = std::fs::read(out.join(file)).with_context(|| format!("{name}: {file}"))?;
        fnv1a(&mut hash, &bytes);
    }
    let d = agent.diagnostics();
    let a = d.actor;
    for x in [
        d.critic_loss[0],
        d.critic_loss[1],
        d.alpha_loss,
        d.alpha,
        d.eps_k,
        d.delta_max,
        d.reference_disagreement,
        d.expert_disagreement,
        d.model_nll[0],
        d.model_nll[1],
    ] {
        fnv1a(&mut hash, &x.to_bits().to_le_bytes());
    }
    fnv1a(&mut hash, format!("{a:?}").as_bytes());
    let c = d.counters;
    println!(
        "{name:<12} updates {:>5}  eps_k {:.6}  digest {hash:016x}",
        c.updates, d.eps_k
    );
    Ok(hash)
}

fn main() -> Result<()> {
    let dir = std::env::temp_dir().join(format!("sac_eo_update_digest_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let small = r#""hidden": 64, "batch_size": 64, "expert_batch_size": 32, "model_batch_size": 64,
        "replay_capacity": 5000, "model_buffer_capacity": 1000, "learning_starts": 200,
        "model_epochs": 2, "seed": 7"#;
    let runs = [
        (
            "scale_free",
            format!(r#"{{{small}, "rule": "scale_free", "actors": "one", "threads": 1}}"#),
            1200,
            true,
        ),
        (
            "two_actors",
            format!(r#"{{{small}, "rule": "scale_free", "threads": 1}}"#),
            1200,
            true,
        ),
        (
            "paper",
            format!(r#"{{{small}, "rule": "paper", "beta": 50, "threads": 1}}"#),
            1200,
            true,
        ),
        (
            "sac",
            format!(r#"{{{small}, "expert_weighting": "sac", "threads": 1}}"#),
            800,
            false,
        ),
        (
            "paper_size",
            r#"{"hidden": 256, "batch_size": 256, "expert_batch_size": 128,
                "model_batch_size": 256, "replay_capacity": 5000, "model_buffer_capacity": 1000,
                "learning_starts": 256, "model_epochs": 1, "seed": 3, "threads": 2, "actors": "one"}"#
                .to_string(),
            400,
            true,
        ),
    ];
    let mut total = FNV_OFFSET;
    for (name, config, steps, expert) in runs {
        let hash = run(name, &config, steps, expert, &dir)?;
        fnv1a(&mut total, &hash.to_le_bytes());
    }
    std::fs::remove_dir_all(&dir).ok();
    println!("update digest {total:016x}");
    Ok(())
}
