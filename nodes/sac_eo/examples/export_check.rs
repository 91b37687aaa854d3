//! Trains a small agent briefly, saves its checkpoint, and prints its deterministic actions for
//! the observations given on stdin, so an independent reader of the checkpoint (the bridge's
//! `checkpoint:` controller, tests in sim_bridge/tests) can check it acts identically.
//!
//! Usage: `cargo run -p sac_eo --example export_check -- --obs-dim 24 --act-dim 6 --out DIR`
//! with a JSON list of observations (each a list of obs-dim numbers) on stdin; prints
//! `{"actions": [[...], ...]}` (in [-1, 1], one row per observation) on stdout.

use std::io::Read;
use std::path::PathBuf;

use anyhow::{ensure, Context, Result};
use clap::Parser;
use sac_eo::{SacEo, SacEoConfig, Transition};

#[derive(Parser)]
struct Args {
    #[arg(long)]
    obs_dim: usize,
    #[arg(long)]
    act_dim: usize,
    /// Hidden units (small, so the example runs in a debug build in well under a second).
    #[arg(long, default_value_t = 32)]
    hidden: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Updates before saving: they move every parameter (LayerNorm included) off its
    /// initialization, so the check covers trained-looking weights.
    #[arg(long, default_value_t = 50)]
    updates: usize,
    /// Checkpoint directory to write.
    #[arg(long)]
    out: PathBuf,
}

fn main() -> Result<()> {
    let args = Args::parse();
    let mut input = String::new();
    std::io::stdin()
        .read_to_string(&mut input)
        .context("reading observations from stdin")?;
    let observations: Vec<Vec<f32>> =
        serde_json::from_str(&input).context("stdin: expected a JSON list of observations")?;
    ensure!(
        observations.len() >= 2,
        "stdin: need at least 2 observations"
    );
    for (row, observation) in observations.iter().enumerate() {
        ensure!(
            observation.len() == args.obs_dim,
            "stdin: observation {row} has {} values, --obs-dim is {}",
            observation.len(),
            args.obs_dim
        );
    }

    let config = SacEoConfig {
        seed: args.seed,
        hidden: args.hidden,
        batch_size: 16,
        expert_batch_size: 16,
        model_batch_size: 16,
        learning_starts: 16,
        threads: 1,
        ..SacEoConfig::default()
    };
    let mut agent = SacEo::new(config, args.obs_dim, args.act_dim)?;
    // Consecutive given observations serve as transitions of sampled actions.
    let mut action = vec![0.0; args.act_dim];
    for (k, pair) in observations.windows(2).cycle().take(64).enumerate() {
        agent.act(&pair[0], false, &mut action)?;
        agent.store_transition(&Transition {
            observation: &pair[0],
            action: &action,
            reward: action.iter().sum::<f32>() + k as f32 * 1e-3,
            next_observation: &pair[1],
            terminal: false,
        })?;
    }
    for _ in 0..args.updates {
        agent.update();
    }
    agent.save(&args.out, false)?;

    let flat: Vec<f32> = observations.concat();
    let mut actions = vec![0.0; observations.len() * args.act_dim];
    agent.act(&flat, true, &mut actions)?;
    let rows: Vec<&[f32]> = actions.chunks(args.act_dim).collect();
    println!("{}", serde_json::json!({ "actions": rows }));
    Ok(())
}
