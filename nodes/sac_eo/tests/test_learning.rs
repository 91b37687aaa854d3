//! Learning tests on the point-mass fixture: SAC solves it within a step budget; SAC-EO, given
//! states of a PD expert, reaches the same return in clearly fewer steps; eps_k rises as the
//! two models come to agree. Everything is seeded, so a run is reproducible on one machine.
mod common;

use std::sync::OnceLock;

use common::*;
use sac_eo::{ExpertWeighting, Rule, SacEo, SacEoConfig};

const SEEDS: [u64; 6] = [0, 1, 2, 3, 4, 5];
const STEP_BUDGET: u64 = 3000;
/// The fixture's state changes are small in raw units, so model disagreement is small too:
/// beta is scaled to it (the paper tunes beta per task family, 50-200 on DeepMind Control).
const BETA: f32 = 1.0;

struct Run {
    /// Environment steps when the deterministic policy first reached the target return.
    steps_to_target: Option<u64>,
    /// (eps_k, delta_max) of every trajectory after updates started.
    eps_history: Vec<(f32, f32)>,
}

/// 95 % of the expert's improvement over random actions (the paper's "95 % of the expert").
fn target_return() -> f32 {
    let random = random_policy_return();
    random + 0.95 * (expert_evaluation_return() - random)
}

fn run(config: SacEoConfig, expert: bool, stop_at_target: bool) -> Run {
    let target = target_return();
    let learning_starts = config.learning_starts as u64;
    let mut agent = SacEo::new(config.clone(), 4, 2).unwrap();
    if expert {
        agent
            .set_expert_trajectories(&expert_trajectories(4, 7).0)
            .unwrap();
    }
    let mut env = PointMass::new(config.seed + 100);
    let mut steps_to_target = None;
    let mut eps_history = Vec::new();
    sac_eo::env::train(&mut agent, &mut env, STEP_BUDGET, |agent, episode| {
        if episode.env_steps > learning_starts {
            eps_history.push((episode.eps_k, episode.delta_max));
            if steps_to_target.is_none() && evaluation_return(agent) >= target {
                steps_to_target = Some(episode.env_steps);
                return !stop_at_target;
            }
        }
        true
    })
    .unwrap();
    Run {
        steps_to_target,
        eps_history,
    }
}

fn config(seed: u64, weighting: ExpertWeighting) -> SacEoConfig {
    SacEoConfig {
        expert_weighting: weighting,
        rule: Rule::Paper,
        beta: Some(BETA),
        ..small_config(seed)
    }
}

fn sac_runs() -> &'static Vec<Run> {
    static RUNS: OnceLock<Vec<Run>> = OnceLock::new();
    RUNS.get_or_init(|| {
        SEEDS
            .iter()
            .map(|&s| run(config(s, ExpertWeighting::Sac), false, true))
            .collect()
    })
}

fn sac_eo_runs() -> &'static Vec<Run> {
    static RUNS: OnceLock<Vec<Run>> = OnceLock::new();
    RUNS.get_or_init(|| {
        SEEDS
            .iter()
            .map(|&s| run(config(s, ExpertWeighting::Adaptive), true, true))
            .collect()
    })
}

#[test]
fn sac_solves_point_mass_within_budget() {
    let steps: Vec<_> = sac_runs().iter().map(|r| r.steps_to_target).collect();
    println!(
        "target return {:.2}; SAC steps to target per seed: {steps:?}",
        target_return()
    );
    assert!(
        steps.iter().all(Option::is_some),
        "SAC missed the target within {STEP_BUDGET} steps: {steps:?}"
    );
}

#[test]
fn sac_eo_reaches_the_target_in_clearly_fewer_steps_than_sac() {
    let steps = |runs: &[Run]| -> Vec<u64> {
        runs.iter()
            .map(|r| r.steps_to_target.unwrap_or(STEP_BUDGET * 2))
            .collect()
    };
    let sac = steps(sac_runs());
    let sac_eo = steps(sac_eo_runs());
    let mean = |v: &[u64]| v.iter().sum::<u64>() as f64 / v.len() as f64;
    println!(
        "steps to target: SAC {sac:?} (mean {:.0}), SAC-EO {sac_eo:?} (mean {:.0})",
        mean(&sac),
        mean(&sac_eo)
    );
    assert!(
        mean(&sac_eo) <= 0.75 * mean(&sac),
        "SAC-EO {sac_eo:?} vs SAC {sac:?}"
    );
    let faster = sac_eo.iter().zip(&sac).filter(|(eo, s)| eo < s).count();
    assert!(
        faster * 4 >= SEEDS.len() * 3,
        "SAC-EO faster on only {faster} of {} seeds",
        SEEDS.len()
    );
}

/// A larger beta than the comparison uses, so eps_k sits mid-range where a rise is visible;
/// full runs, not stopped at the target.
#[test]
fn eps_k_rises_as_the_models_agree() {
    for seed in [0, 1] {
        let config = SacEoConfig {
            beta: Some(10.0),
            ..config(seed, ExpertWeighting::Adaptive)
        };
        let history = run(config, true, false).eps_history;
        let mean = |part: &[(f32, f32)]| {
            let n = part.len() as f32;
            (
                part.iter().map(|p| p.0).sum::<f32>() / n,
                part.iter().map(|p| p.1).sum::<f32>() / n,
            )
        };
        let (early_eps, early_delta) = mean(&history[..5]);
        let (late_eps, late_delta) = mean(&history[history.len() - 5..]);
        println!("seed {seed}: eps_k {early_eps:.2} -> {late_eps:.2}, delta_max {early_delta:.3} -> {late_delta:.3} (first and last 5 trajectories)");
        assert!(
            late_eps > early_eps + 0.1,
            "seed {seed}: (eps_k, delta_max) per trajectory {history:?}"
        );
        assert!(
            late_delta < 0.7 * early_delta,
            "seed {seed}: (eps_k, delta_max) per trajectory {history:?}"
        );
    }
}
