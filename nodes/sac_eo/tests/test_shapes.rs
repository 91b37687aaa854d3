//! The paper's sizes (256-256 networks, batch 1024, expert batch 256, buffers 1e6 / 1e5) on
//! DeepMind-Control-like dimensions: every stage runs and produces finite values of the right
//! shapes.
use nn_engine::rng::Rng;
use sac_eo::{SacEo, SacEoConfig, Transition};

const OBS: usize = 24;
const ACT: usize = 6;

#[test]
fn paper_sized_agent_runs_every_stage() {
    let config = SacEoConfig {
        learning_starts: 1,
        ..Default::default()
    };
    assert_eq!(config.batch_size, 1024);
    let mut agent = SacEo::new(config, OBS, ACT).unwrap();
    let mut rng = Rng::seed_from(3);
    let random_state = |rng: &mut Rng| (0..OBS).map(|_| rng.symmetric(1.0)).collect::<Vec<f32>>();
    let trajectories: Vec<Vec<Vec<f32>>> = (0..2)
        .map(|_| (0..20).map(|_| random_state(&mut rng)).collect())
        .collect();
    agent.set_expert_trajectories(&trajectories).unwrap();
    let mut obs = random_state(&mut rng);
    let mut action = vec![0.0; ACT];
    for _ in 0..300 {
        agent.act(&obs, false, &mut action).unwrap();
        assert!(action.iter().all(|a| (-1.0..=1.0).contains(a)));
        let next = random_state(&mut rng);
        agent
            .store_transition(&Transition {
                observation: &obs,
                action: &action,
                reward: rng.symmetric(1.0),
                next_observation: &next,
                terminal: false,
            })
            .unwrap();
        obs = next;
    }
    agent.start_trajectory();
    assert_eq!(agent.update(), 1);
    let d = agent.diagnostics();
    assert!(
        d.eps_k > 0.0 && d.eps_k <= 1.0 && d.delta_max.is_finite(),
        "{d:?}"
    );
    assert!(d.model_nll.iter().all(|v| v.is_finite()), "{d:?}");
    assert!(
        d.critic_loss
            .iter()
            .chain(&d.actor.expert_mse)
            .all(|v| v.is_finite())
            && d.actor.total.is_finite()
    );
    assert_eq!(
        (d.expert_states, d.expert_pairs, d.replay_len),
        (40, 38, 300)
    );

    let batch: Vec<f32> = (0..3).flat_map(|_| random_state(&mut rng)).collect();
    let mut actions = vec![0.0; 3 * ACT];
    agent.act(&batch, true, &mut actions).unwrap();
    assert!(actions.iter().all(|a| a.is_finite() && a.abs() <= 1.0));
    assert!(agent.act(&batch, true, &mut actions[..ACT]).is_err());
}

#[test]
fn agent_can_move_to_and_be_shared_with_other_threads() {
    fn thread_safe<T: Send + Sync>() {}
    thread_safe::<SacEo>();
}
