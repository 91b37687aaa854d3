//! `expert_replay_fraction`: expert pairs take the last rows of D_b, labeled with the eps_k
//! actor's mean action and the reward model's reward, and the reward model learns from D_b.
use nn_engine::nn::{Activations, Bounded, SquashedGaussian};
use nn_engine::rng::Rng;
use sac_eo::algorithm::{mix_in_expert_transitions, reward_model_step};
use sac_eo::buffer::Batch;
use sac_eo::parts::{Actor, ExpertSet, RewardModel};
use sac_eo::{Error, SacEoConfig};

const OBS: usize = 3;
const ACT: usize = 2;
const ROWS: usize = 8;
const EXPERT_ROWS: usize = 3;
/// A value no expert state, action or reward below takes.
const UNTOUCHED: f32 = 100.0;

/// Two trajectories of 4 and 3 states, state t = [t, t + 0.25, -t] (so each row names its t).
fn expert_set() -> ExpertSet {
    let states: Vec<f32> = (0..7)
        .flat_map(|t| {
            let t = t as f32;
            [t, t + 0.25, -t]
        })
        .collect();
    ExpertSet {
        states,
        // (0,1), (1,2), (2,3) in the first trajectory, (4,5), (5,6) in the second.
        pairs: vec![0, 1, 2, 4, 5],
        trajectory_starts: vec![0, 4],
    }
}

fn filled_batch() -> Batch {
    let mut batch = Batch::new(OBS, ACT, ROWS);
    for field in [
        &mut batch.observations,
        &mut batch.actions,
        &mut batch.rewards,
        &mut batch.next_observations,
        &mut batch.terminals,
    ] {
        field.fill(UNTOUCHED);
    }
    batch
}

#[test]
fn expert_transitions_take_the_last_rows_with_the_actors_action_and_the_models_reward() {
    let expert = expert_set();
    let mut rng = Rng::seed_from(1);
    let log_std = Bounded::centred(-5.0, 2.0, 0.3f32.ln());
    let mut actor = Actor::new(OBS, ACT, 16, ROWS, 1e-3, log_std, &mut rng);
    let mut model = RewardModel::new(OBS, ACT, 16, ROWS, EXPERT_ROWS, 1e-3, &mut rng);
    let mut batch = filled_batch();
    mix_in_expert_transitions(&expert, &mut actor, &mut model, &mut rng, &mut batch);

    let first = ROWS - EXPERT_ROWS;
    assert!(batch.observations[..first * OBS]
        .iter()
        .all(|&v| v == UNTOUCHED));
    assert!(batch.actions[..first * ACT].iter().all(|&v| v == UNTOUCHED));
    assert!(batch.rewards[..first].iter().all(|&v| v == UNTOUCHED));
    assert!(batch.terminals[..first].iter().all(|&v| v == UNTOUCHED));

    let mut acts = Activations::new(actor.net.shape, 1);
    let mut reward_acts = Activations::new(model.fit.net.shape, 1);
    for row in first..ROWS {
        let state = &batch.observations[row * OBS..(row + 1) * OBS];
        let t = state[0] as usize;
        assert!(
            expert.pairs.contains(&t),
            "row {row}: state {state:?} has no successor"
        );
        assert_eq!(state, &expert.states[t * OBS..(t + 1) * OBS]);
        let next = &batch.next_observations[row * OBS..(row + 1) * OBS];
        assert_eq!(
            next,
            &expert.states[(t + 1) * OBS..(t + 2) * OBS],
            "row {row}"
        );
        assert_eq!(batch.terminals[row], 0.0);

        actor.net.forward(state, acts.view(1));
        let mut action = [0.0; ACT];
        SquashedGaussian::mean_action(acts.output(1), ACT, &mut action);
        assert_eq!(
            &batch.actions[row * ACT..(row + 1) * ACT],
            &action,
            "row {row}"
        );

        let input: Vec<f32> = next.iter().chain(&action).copied().collect();
        model.fit.net.forward(&input, reward_acts.view(1));
        assert_eq!(batch.rewards[row], reward_acts.output(1)[0], "row {row}");
    }
}

#[test]
fn the_reward_model_fits_the_rewards_of_its_batches() {
    let mut rng = Rng::seed_from(2);
    let mut model = RewardModel::new(OBS, ACT, 32, ROWS, EXPERT_ROWS, 3e-3, &mut rng);
    // r = 2 s'_0 - a_1 + 0.5 s'_2 a_0: what the model sees is all it needs.
    let mut batch = Batch::new(OBS, ACT, ROWS);
    let draw = |batch: &mut Batch, rng: &mut Rng| {
        for v in batch.next_observations.iter_mut().chain(&mut batch.actions) {
            *v = rng.symmetric(1.0);
        }
        for row in 0..ROWS {
            let (next, action) = (
                &batch.next_observations[row * OBS..],
                &batch.actions[row * ACT..],
            );
            batch.rewards[row] = 2.0 * next[0] - action[1] + 0.5 * next[2] * action[0];
        }
    };
    let mut first_losses = 0.0;
    let mut last_losses = 0.0;
    for step in 0..3000 {
        draw(&mut batch, &mut rng);
        let loss = reward_model_step(&mut model, &batch);
        assert!(loss.is_finite());
        if step < 100 {
            first_losses += loss;
        } else if step >= 2900 {
            last_losses += loss;
        }
    }
    assert!(
        last_losses < 0.02 * first_losses,
        "mean loss {} over the last 100 steps against {} over the first 100",
        last_losses / 100.0,
        first_losses / 100.0
    );
}

#[test]
fn a_fraction_that_leaves_no_row_of_either_kind_is_refused() {
    for fraction in [1.0, -0.1, 0.001, 0.999] {
        let config = SacEoConfig {
            batch_size: 256,
            expert_replay_fraction: fraction,
            ..Default::default()
        };
        match config.validated() {
            Err(Error::Config { field, value, .. }) => {
                assert_eq!(field, "expert_replay_fraction");
                assert!(value.starts_with(&fraction.to_string()), "{value}");
            }
            other => panic!("fraction {fraction}: {other:?}"),
        }
    }
    let config = SacEoConfig {
        batch_size: 256,
        expert_replay_fraction: 0.25,
        ..Default::default()
    };
    assert_eq!(config.validated().unwrap().expert_replay_rows(), 64);
}
