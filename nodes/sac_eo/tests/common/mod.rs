//! Test fixture: a 2-D point mass that must be driven to the origin and held there, plus a
//! PD controller as the expert. A fixture only; the product trains on MuJoCo via the bridge.
#![allow(dead_code)] // each test binary uses its own subset of these helpers

use nn_engine::rng::Rng;
use sac_eo::env::{Environment, Step};

pub const EPISODE_STEPS: usize = 50;
const DT: f32 = 0.1;
const MAX_ACCEL: f32 = 10.0;
const MAX_SPEED: f32 = 3.0;

/// State [x, y, vx, vy]; action: acceleration in [-1, 1]^2 (scaled by MAX_ACCEL); reward
/// -|position| per step; 50-step episodes ending in truncation.
#[derive(Clone)]
pub struct PointMass {
    state: [f32; 4],
    steps: usize,
    rng: Rng,
}

impl PointMass {
    pub fn new(seed: u64) -> Self {
        PointMass {
            state: [0.0; 4],
            steps: 0,
            rng: Rng::seed_from(seed),
        }
    }
}

impl Environment for PointMass {
    fn observation_dim(&self) -> usize {
        4
    }
    fn action_dim(&self) -> usize {
        2
    }
    fn episode_length(&self) -> usize {
        EPISODE_STEPS
    }
    fn reset(&mut self) -> Vec<f32> {
        self.state = [self.rng.symmetric(1.0), self.rng.symmetric(1.0), 0.0, 0.0];
        self.steps = 0;
        self.state.to_vec()
    }
    fn step(&mut self, action: &[f32]) -> Step {
        for (k, &a) in action.iter().enumerate().take(2) {
            let a = a.clamp(-1.0, 1.0) * MAX_ACCEL;
            self.state[2 + k] = (self.state[2 + k] + DT * a).clamp(-MAX_SPEED, MAX_SPEED);
            self.state[k] = (self.state[k] + DT * self.state[2 + k]).clamp(-2.0, 2.0);
        }
        self.steps += 1;
        let distance = (self.state[0].powi(2) + self.state[1].powi(2)).sqrt();
        Step {
            observation: self.state.to_vec(),
            reward: -distance,
            terminal: false,
            truncated: self.steps >= EPISODE_STEPS,
        }
    }
}

/// The expert: a PD controller.
pub fn expert_action(state: &[f32]) -> [f32; 2] {
    let mut a = [0.0; 2];
    for k in 0..2 {
        a[k] = (-2.5 * state[k] - 1.0 * state[2 + k]).clamp(-1.0, 1.0);
    }
    a
}

/// Expert trajectories (states only) and their mean return.
pub fn expert_trajectories(count: usize, seed: u64) -> (Vec<Vec<Vec<f32>>>, f32) {
    let mut env = PointMass::new(seed);
    let mut trajectories = Vec::new();
    let mut total = 0.0;
    for _ in 0..count {
        let mut state = env.reset();
        let mut states = vec![state.clone()];
        loop {
            let step = env.step(&expert_action(&state));
            total += step.reward;
            state = step.observation;
            states.push(state.clone());
            if step.truncated {
                break;
            }
        }
        trajectories.push(states);
    }
    (trajectories, total / count as f32)
}

/// Mean deterministic return over the same 5 start states every time.
pub fn evaluation_return(agent: &mut sac_eo::SacEo) -> f32 {
    let mut env = PointMass::new(99);
    (0..5)
        .map(|_| sac_eo::env::evaluate(agent, &mut env).unwrap())
        .sum::<f32>()
        / 5.0
}

/// Small networks and batches so learning tests run in seconds in debug builds.
pub fn small_config(seed: u64) -> sac_eo::SacEoConfig {
    sac_eo::SacEoConfig {
        seed,
        hidden: 64,
        batch_size: 128,
        expert_batch_size: 64,
        model_batch_size: 128,
        replay_capacity: 20_000,
        model_buffer_capacity: 2_000,
        learning_starts: 500,
        actor_lr: 1e-3,
        critic_lr: 1e-3,
        model_lr: 1e-3,
        threads: 1,
        ..Default::default()
    }
}

/// Mean return of uniformly random actions over the evaluation start states.
pub fn random_policy_return() -> f32 {
    let mut env = PointMass::new(99);
    let mut rng = Rng::seed_from(0);
    let mut total = 0.0;
    for _ in 0..5 {
        env.reset();
        loop {
            let step = env.step(&[rng.symmetric(1.0), rng.symmetric(1.0)]);
            total += step.reward;
            if step.truncated {
                break;
            }
        }
    }
    total / 5.0
}

/// Mean return of the expert controller over the evaluation start states.
pub fn expert_evaluation_return() -> f32 {
    let mut env = PointMass::new(99);
    let mut total = 0.0;
    for _ in 0..5 {
        let mut state = env.reset();
        loop {
            let step = env.step(&expert_action(&state));
            total += step.reward;
            state = step.observation;
            if step.truncated {
                break;
            }
        }
    }
    total / 5.0
}

/// Stores `steps` transitions of a 3-D state drifting along its first axis, all with `action`
/// and `reward`: enough data in D and D^m for updates and model training.
pub fn store_drifting_states(agent: &mut sac_eo::SacEo, steps: usize, action: &[f32], reward: f32) {
    for step in 0..steps {
        let observation = [step as f32 * 0.01, 0.5, -0.5];
        let next_observation = [observation[0] + 0.01, 0.5, -0.5];
        agent
            .store_transition(&sac_eo::Transition {
                observation: &observation,
                action,
                reward,
                next_observation: &next_observation,
                terminal: false,
            })
            .unwrap();
    }
}
