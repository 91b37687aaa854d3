//! The expert-model report: its maximum disagreement is exactly Algorithm 1's delta_max, every
//! state with a successor has both models' errors, and the errors fall as the models learn.
mod common;

use common::*;
use sac_eo::SacEo;

#[test]
fn report_matches_delta_max_and_model_errors_fall_with_training() {
    let mut agent = SacEo::new(small_config(3), 4, 2).unwrap();
    let (trajectories, _) = expert_trajectories(2, 11);
    agent.set_expert_trajectories(&trajectories).unwrap();
    let mut env = PointMass::new(5);
    let mut errors = Vec::new();
    sac_eo::env::train(&mut agent, &mut env, 1500, |agent, _| {
        let report = agent.expert_model_report();
        let states: usize = trajectories.iter().map(Vec::len).sum();
        assert_eq!(report.disagreement.len(), states);
        let with_successor: Vec<[f32; 2]> = report.model_error.iter().flatten().copied().collect();
        assert_eq!(with_successor.len(), states - trajectories.len());
        for (row, error) in report.model_error.iter().enumerate() {
            // The last state of each trajectory has no successor.
            let last = report.step_in_trajectory[row] == trajectories[0].len() - 1;
            assert_eq!(error.is_none(), last, "row {row}");
        }
        let mean = with_successor.iter().map(|e| e[0] + e[1]).sum::<f32>()
            / (2 * with_successor.len()) as f32;
        errors.push(mean);
        true
    })
    .unwrap();
    // delta_max is taken at a trajectory's start, with the policy and models of then.
    agent.start_trajectory();
    let report = agent.expert_model_report();
    let max = report.disagreement.iter().copied().fold(0.0f32, f32::max);
    assert_eq!(max, agent.diagnostics().delta_max);
    let (first, last) = (errors[1], *errors.last().unwrap());
    assert!(
        last < 0.5 * first,
        "mean model error on expert transitions per trajectory: {errors:?}"
    );
}
