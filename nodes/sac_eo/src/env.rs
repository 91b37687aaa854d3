//! The in-process training loop of Algorithm 1 over any [`Environment`].

use crate::{Error, SacEo, Transition};

/// What one environment step returns.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    pub observation: Vec<f32>,
    pub reward: f32,
    /// A terminal state: no bootstrapping from it.
    pub terminal: bool,
    /// The episode was cut off (time limit): bootstrapping continues, but a new episode starts.
    pub truncated: bool,
}

/// A reset/step environment with actions in [-1, 1]^act_dim.
pub trait Environment {
    fn observation_dim(&self) -> usize;
    fn action_dim(&self) -> usize;
    fn reset(&mut self) -> Vec<f32>;
    fn step(&mut self, action: &[f32]) -> Step;
}

/// One finished episode of [`train`].
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeSummary {
    /// Transitions stored so far (D's total insertions).
    pub env_steps: u64,
    pub episode_return: f32,
    pub length: usize,
    pub eps_k: f32,
    pub delta_max: f32,
}

/// Runs whole episodes of Algorithm 1 until at least `steps` more transitions are stored:
/// start-of-trajectory work (lines 3-6), then per step act, step, store, update (lines 8-18).
/// `on_episode` sees every finished episode; returning `false` stops after it.
pub fn train<E: Environment>(
    agent: &mut SacEo,
    env: &mut E,
    steps: u64,
    mut on_episode: impl FnMut(&mut SacEo, &EpisodeSummary) -> bool,
) -> Result<(), Error> {
    let end = agent.counters().env_steps + steps;
    let mut action = vec![0.0; agent.act_dim()];
    while agent.counters().env_steps < end {
        agent.start_trajectory();
        let mut observation = env.reset();
        let mut episode_return = 0.0;
        let mut length = 0;
        loop {
            agent.act(&observation, false, &mut action)?;
            let step = env.step(&action);
            let stored = agent.store_transition(&Transition {
                observation: &observation,
                action: &action,
                reward: step.reward,
                next_observation: &step.observation,
                terminal: step.terminal,
            });
            // A rejected transition is counted and logged by the agent; the episode goes on.
            if stored.is_ok() {
                agent.update();
            }
            episode_return += step.reward;
            length += 1;
            observation = step.observation;
            if step.terminal || step.truncated {
                break;
            }
        }
        let summary = EpisodeSummary {
            env_steps: agent.counters().env_steps,
            episode_return,
            length,
            eps_k: agent.eps_k(),
            delta_max: agent.diagnostics().delta_max,
        };
        if !on_episode(agent, &summary) {
            break;
        }
    }
    Ok(())
}

/// Return of one deterministic episode (tanh(mean) actions), for evaluation.
pub fn evaluate<E: Environment>(agent: &mut SacEo, env: &mut E) -> Result<f32, Error> {
    let mut observation = env.reset();
    let mut action = vec![0.0; agent.act_dim()];
    let mut total = 0.0;
    loop {
        agent.act(&observation, true, &mut action)?;
        let step = env.step(&action);
        total += step.reward;
        observation = step.observation;
        if step.terminal || step.truncated {
            return Ok(total);
        }
    }
}
