//! The two rules differ only in how they weigh the expert term: without one (SAC), both train
//! the same networks bit for bit, and the scale-free rule's second actor learns only beside an
//! expert term.
mod common;

use common::{expert_trajectories, small_config, PointMass, EPISODE_STEPS};
use sac_eo::{Actors, BellmanTargets, ExpertWeighting, Rule, SacEo, SacEoConfig, StateWeights};

/// The networks (weights.safetensors) after 4 episodes of SAC under `rule`.
fn sac_weights(rule: Rule, seed: u64) -> Vec<u8> {
    let mut config = small_config(seed);
    config.rule = rule;
    config.expert_weighting = ExpertWeighting::Sac;
    config.learning_starts = 100;
    config.threads = 2;
    let mut agent = SacEo::new(config, 4, 2).unwrap();
    let mut env = PointMass::new(7);
    sac_eo::env::train(&mut agent, &mut env, 4 * EPISODE_STEPS as u64, |_, _| true).unwrap();
    assert!(agent.counters().updates > 100);
    saved_weights(&agent, &format!("rules_{rule:?}_{seed}"))
}

/// The agent's networks as its checkpoint stores them (weights.safetensors).
fn saved_weights(agent: &SacEo, name: &str) -> Vec<u8> {
    let dir = std::env::temp_dir().join(format!("sac_eo_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    agent.save(&dir, false).unwrap();
    let weights = std::fs::read(dir.join("weights.safetensors")).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    weights
}

#[test]
fn sac_is_the_same_under_both_rules() {
    let paper = sac_weights(Rule::Paper, 3);
    assert!(paper == sac_weights(Rule::ScaleFree, 3));
    // The comparison can fail: another seed trains other weights.
    assert!(paper != sac_weights(Rule::ScaleFree, 4));
}

/// An adaptive scale-free agent (its config changed by `adjust`) trained for `episodes`
/// episodes, with or without expert trajectories.
fn trained_agent(adjust: impl FnOnce(&mut SacEoConfig), with_expert: bool, episodes: u64) -> SacEo {
    let mut config = small_config(5);
    config.learning_starts = 100;
    adjust(&mut config);
    let mut agent = SacEo::new(config, 4, 2).unwrap();
    if with_expert {
        for trajectory in &expert_trajectories(4, 11).0 {
            agent.add_expert_trajectory(trajectory).unwrap();
        }
    }
    let mut env = PointMass::new(7);
    sac_eo::env::train(
        &mut agent,
        &mut env,
        episodes * EPISODE_STEPS as u64,
        |_, _| true,
    )
    .unwrap();
    agent
}

/// An agent of the scale-free rule (its config changed by `adjust`) trained for `episodes`
/// episodes of PointMass with the same expert trajectories.
fn scale_free_agent(adjust: impl FnOnce(&mut SacEoConfig), episodes: u64) -> SacEo {
    let scale_free = |config: &mut SacEoConfig| {
        config.rule = Rule::ScaleFree;
        adjust(config);
    };
    trained_agent(scale_free, true, episodes)
}

/// The networks after 4 episodes with the given `state_weights` (None: the rule's).
fn scale_free_weights(state_weights: Option<StateWeights>) -> Vec<u8> {
    let agent = scale_free_agent(|config| config.state_weights = state_weights, 4);
    assert!(agent.diagnostics().eps_k > 0.0);
    saved_weights(&agent, &format!("state_weights_{state_weights:?}"))
}

#[test]
fn state_weights_override_only_their_component() {
    let default = scale_free_weights(None);
    assert!(default == scale_free_weights(Some(StateWeights::Uniform)));
    // Trust-weighted rows train other weights: the component is in the update.
    assert!(default != scale_free_weights(Some(StateWeights::Trust)));
}

#[test]
fn min_eps_is_the_least_eps_k_of_the_scale_free_rule() {
    let eps_k = |min_eps: f32| {
        scale_free_agent(|config| config.min_eps = min_eps, 2)
            .diagnostics()
            .eps_k
    };
    let trusted = eps_k(0.0);
    assert!(trusted > 0.0 && trusted < 1.0, "{trusted}");
    // A floor below the trust changes nothing; above it, eps_k is the floor.
    assert_eq!(eps_k(trusted / 2.0), trusted);
    let floor = (trusted + 1.0) / 2.0;
    assert_eq!(eps_k(floor), floor);
}

/// The deterministic actions of `agent` (those of the actor it evaluates) at a few states.
fn evaluated_actions(agent: &mut SacEo) -> Vec<f32> {
    let states = [0.3, -0.2, 0.1, 0.0, -0.7, 0.5, -0.4, 0.2];
    let mut actions = vec![0.0; 4];
    agent.act(&states, true, &mut actions).unwrap();
    actions
}

fn two_actor_agent(actors: Actors, with_expert: bool) -> SacEo {
    trained_agent(|config| config.actors = Some(actors), with_expert, 6)
}

#[test]
fn the_second_actor_learns_and_acts_only_beside_an_expert_term() {
    // No expert data: the partner neither learns nor acts, and the agent is the one-actor SAC.
    let mut alone = two_actor_agent(Actors::ChosenByReturn, false);
    let mut one = two_actor_agent(Actors::One, false);
    assert_eq!(evaluated_actions(&mut alone), evaluated_actions(&mut one));
    let choice = alone.diagnostics().actor_choice;
    assert!(choice.mean_returns.iter().all(|r| r.is_nan()), "{choice:?}");
    assert_eq!(
        alone.diagnostics().partner_actor,
        sac_eo::ActorLoss::default()
    );

    // With expert data both actors learn (the partner's loss has its expert term) and both
    // have acted a judged trajectory once the updates began.
    let with_expert = two_actor_agent(Actors::ChosenByReturn, true);
    let diagnostics = with_expert.diagnostics();
    let choice = diagnostics.actor_choice;
    assert!(
        choice.mean_returns.iter().all(|r| r.is_finite()),
        "{choice:?}"
    );
    assert!(
        diagnostics.partner_actor.expert_mse[0] > 0.0,
        "{diagnostics:?}"
    );
    assert!(
        diagnostics.partner_actor.action_gradient[1] > 0.0,
        "{diagnostics:?}"
    );
    let one = two_actor_agent(Actors::One, true).diagnostics();
    assert_eq!(one.partner_actor, sac_eo::ActorLoss::default());
    assert!(one.actor_choice.mean_returns.iter().all(|r| r.is_nan()));
}

#[test]
fn better_actor_targets_change_the_update_only_beside_an_expert_term() {
    let weights = |targets: BellmanTargets, with_expert: bool| {
        let agent = trained_agent(
            |config| config.bellman_targets = Some(targets),
            with_expert,
            3,
        );
        saved_weights(&agent, &format!("targets_{targets:?}_{with_expert}"))
    };
    // Without expert data the partner does not learn: one actor, the same SAC bit for bit.
    assert!(weights(BellmanTargets::Partner, false) == weights(BellmanTargets::BetterActor, false));
    assert!(weights(BellmanTargets::Partner, true) != weights(BellmanTargets::BetterActor, true));
}

#[test]
fn expert_replay_changes_the_update_only_beside_an_expert_term() {
    let actions = |fraction: f32, with_expert: bool| {
        let mut agent = trained_agent(
            |config| config.expert_replay_fraction = fraction,
            with_expert,
            3,
        );
        evaluated_actions(&mut agent)
    };
    // Without expert data nothing is mixed in and the reward model draws nothing from the
    // agent's generator: the same SAC-EO bit for bit.
    assert_eq!(actions(0.0, false), actions(0.25, false));
    assert_ne!(actions(0.0, true), actions(0.25, true));
}
