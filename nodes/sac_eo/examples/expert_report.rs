//! How a checkpoint's forward models fare on its expert states: the distribution of the models'
//! disagreement (delta_max is its maximum), where in the trajectories it peaks, and each model's
//! error against the expert's actual next states, at the policy's deterministic action.
//!
//! `cargo run --release -p sac_eo --example expert_report -- RUN_DIR/checkpoint [--json]`

use anyhow::{Context as _, Result};
use clap::Parser;

#[derive(Parser)]
struct Cli {
    /// A learner checkpoint directory.
    checkpoint: std::path::PathBuf,
    /// One JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

fn quantiles(values: &mut [f32]) -> [f32; 5] {
    values.sort_by(f32::total_cmp);
    let at = |q: f64| values[((values.len() - 1) as f64 * q).round() as usize];
    [at(0.0), at(0.5), at(0.9), at(0.99), at(1.0)]
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let mut agent = sac_eo::SacEo::load(&cli.checkpoint)
        .with_context(|| format!("cannot load {}", cli.checkpoint.display()))?;
    let report = agent.expert_model_report();
    anyhow::ensure!(
        !report.disagreement.is_empty(),
        "{} holds no expert states",
        cli.checkpoint.display()
    );
    let argmax = (0..report.disagreement.len())
        .max_by(|&a, &b| report.disagreement[a].total_cmp(&report.disagreement[b]))
        .expect("not empty");
    // Disagreement without each trajectory's first steps (the reset transient).
    let mut settled: Vec<f32> = report
        .disagreement
        .iter()
        .zip(&report.step_in_trajectory)
        .filter(|(_, &step)| step >= 10)
        .map(|(&d, _)| d)
        .collect();
    let mut disagreement = report.disagreement.clone();
    let mut errors: Vec<f32> = report
        .model_error
        .iter()
        .flatten()
        .flatten()
        .copied()
        .collect();
    let [d_min, d_median, d_p90, d_p99, d_max] = quantiles(&mut disagreement);
    let settled_max = quantiles(&mut settled)[4];
    let [e_min, e_median, e_p90, e_p99, e_max] = quantiles(&mut errors);
    let counters = agent.counters();
    let diagnostics = agent.diagnostics();
    if cli.json {
        println!(
            "{}",
            serde_json::json!({
                "env_steps": counters.env_steps,
                "eps_k": diagnostics.eps_k,
                "expert_states": report.disagreement.len(),
                "disagreement": {"min": d_min, "median": d_median, "p90": d_p90, "p99": d_p99,
                    "max": d_max, "max_at_step": report.step_in_trajectory[argmax],
                    "max_from_step_10": settled_max},
                "model_error": {"min": e_min, "median": e_median, "p90": e_p90, "p99": e_p99,
                    "max": e_max},
            })
        );
        return Ok(());
    }
    println!(
        "{}: {} env steps, eps_k {:.5}, {} expert states",
        cli.checkpoint.display(),
        counters.env_steps,
        diagnostics.eps_k,
        report.disagreement.len()
    );
    println!("| raw state units | min | median | p90 | p99 | max |");
    println!("|---|---|---|---|---|---|");
    println!("| disagreement ||m1 - m2|| | {d_min:.4} | {d_median:.4} | {d_p90:.4} | {d_p99:.4} | {d_max:.4} |");
    println!("| model error ||m_i - s'|| | {e_min:.4} | {e_median:.4} | {e_p90:.4} | {e_p99:.4} | {e_max:.4} |");
    println!(
        "delta_max is at step {} of its trajectory; from step 10 on the maximum is {settled_max:.4}",
        report.step_in_trajectory[argmax]
    );
    Ok(())
}
