//! Numerical safety: NaN/inf never reaches a mini-batch; bad inputs are errors naming the field.
mod common;

use sac_eo::{Disagreement, ExpertErrorUnits, SacEo, SacEoConfig, Transition};

fn agent() -> SacEo {
    let config = SacEoConfig {
        hidden: 16,
        batch_size: 16,
        expert_batch_size: 8,
        model_batch_size: 16,
        replay_capacity: 1000,
        model_buffer_capacity: 1000,
        learning_starts: 10,
        threads: 1,
        ..Default::default()
    };
    SacEo::new(config, 3, 1).unwrap()
}

#[test]
fn non_finite_transitions_are_rejected_counted_and_never_poison_updates() {
    let mut agent = agent();
    let trajectory: Vec<Vec<f32>> = (0..10).map(|t| vec![t as f32 * 0.1, 0.0, 1.0]).collect();
    agent.set_expert_trajectories(&[trajectory]).unwrap();
    let poisons = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
    let mut rejected = 0;
    for step in 0..200 {
        let obs = [step as f32 * 0.01, 0.5, -0.5];
        let mut next = [obs[0] + 0.01, 0.5, -0.5];
        let mut action = [0.25];
        let mut reward = 1.0;
        match step % 5 {
            1 => next[1] = poisons[step % 3],
            2 => action[0] = poisons[step % 3],
            3 => reward = poisons[step % 3],
            _ => {}
        }
        let result = agent.store_transition(&Transition {
            observation: &obs,
            action: &action,
            reward,
            next_observation: &next,
            terminal: false,
        });
        if (1..=3).contains(&(step % 5)) {
            let err = result.unwrap_err().to_string();
            assert!(err.contains("NaN/inf"), "{err}");
            rejected += 1;
        } else {
            result.unwrap();
        }
        if step % 50 == 0 {
            agent.start_trajectory();
        }
        agent.update();
    }
    let d = agent.diagnostics();
    assert_eq!(d.counters.rejected_transitions, rejected);
    assert_eq!(d.replay_len as u64, 200 - rejected);
    assert!(d.counters.updates > 100);
    let finite = d
        .critic_loss
        .iter()
        .chain(&d.actor.expert_mse)
        .chain(&d.model_nll)
        .chain([&d.actor.total, &d.alpha, &d.eps_k, &d.delta_max]);
    for v in finite {
        assert!(v.is_finite(), "{d:?}");
    }
    let mut action = [0.0];
    agent.act(&[0.1, 0.2, 0.3], false, &mut action).unwrap();
    assert!(action[0].is_finite());
}

#[test]
fn bad_inputs_are_errors_naming_what_is_wrong() {
    let mut agent = agent();
    let err = agent.store_transition(&Transition {
        observation: &[0.0; 2],
        action: &[0.0],
        reward: 0.0,
        next_observation: &[0.0; 3],
        terminal: false,
    });
    assert!(err
        .unwrap_err()
        .to_string()
        .contains("`observation`: expected 3 values, got 2"));
    let err = agent
        .set_expert_trajectories(&[vec![vec![0.0; 3], vec![0.0, f32::NAN, 0.0]]])
        .unwrap_err();
    assert!(
        err.to_string()
            .contains("trajectory 0: state 1 value 1 is NaN"),
        "{err}"
    );
    assert_eq!(agent.diagnostics().expert_states, 0);
    let err = agent.add_expert_trajectory(&[vec![0.0; 3]]).unwrap_err();
    assert!(err.to_string().contains("at least 2"), "{err}");
    let err = agent
        .act(&[f32::INFINITY, 0.0, 0.0], true, &mut [0.0])
        .unwrap_err();
    assert!(err.to_string().contains("observations"), "{err}");
    let bad = SacEoConfig {
        tau: 2.0,
        ..Default::default()
    };
    let err = SacEo::new(bad, 3, 1).err().unwrap().to_string();
    assert!(err.contains("`tau` = 2"), "{err}");
    for (bad, field) in [
        (
            SacEoConfig {
                trust_exponent: 0.0,
                ..Default::default()
            },
            "`trust_exponent` = 0",
        ),
        (
            SacEoConfig {
                beta: Some(f32::INFINITY),
                ..Default::default()
            },
            "`beta` = inf",
        ),
        (
            SacEoConfig {
                min_eps: 1.5,
                ..Default::default()
            },
            "`min_eps` = 1.5",
        ),
    ] {
        let err = SacEo::new(bad, 3, 1).err().unwrap().to_string();
        assert!(err.contains(field), "{err}");
    }
    // A rule's component is overridden by its own field, the others stay the rule's.
    let paper: SacEoConfig =
        serde_json::from_str(r#"{"rule": "paper", "expert_error_units": "delta_std"}"#).unwrap();
    let components = paper.components();
    assert_eq!(components.beta, 100.0);
    assert_eq!(components.expert_error_units, ExpertErrorUnits::DeltaStd);
    assert_eq!(components.disagreement, Disagreement::Max);
    let partial: SacEoConfig =
        serde_json::from_str(r#"{"beta": 50, "expert_weighting": "fixed"}"#).unwrap();
    assert_eq!(
        (partial.beta, partial.batch_size, partial.actor_lr),
        (Some(50.0), 1024, 1e-4)
    );
    let err = serde_json::from_str::<SacEoConfig>(r#"{"betta": 3}"#)
        .unwrap_err()
        .to_string();
    assert!(err.contains("betta"), "{err}");
}

#[test]
fn replacing_the_expert_set_mid_trajectory_is_safe() {
    let mut agent = agent();
    let long: Vec<Vec<f32>> = (0..30).map(|t| vec![t as f32 * 0.1, 0.0, 1.0]).collect();
    agent.set_expert_trajectories(&[long]).unwrap();
    common::store_drifting_states(&mut agent, 40, &[0.1], 0.0);
    agent.start_trajectory();
    assert!(agent.eps_k() > 0.0);
    agent.update();
    // D^e_b holds pair indices up to 28; the new set has 2 pairs.
    agent
        .set_expert_trajectories(&[vec![vec![0.0; 3]; 3]])
        .unwrap();
    assert_eq!(agent.eps_k(), 0.0);
    agent.update();
    agent.start_trajectory();
    assert!(agent.eps_k() > 0.0);
    agent.update();
    assert_eq!(agent.counters().updates, 3);
}
