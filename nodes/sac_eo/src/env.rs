//! Algorithm 1 in process over any [`Environment`]: [`train`] drives the one training loop
//! ([`crate::training`]) with one env.

use crate::training::{EnvStep, EvalSchedule, Recorded, Training};
use crate::{Error, SacEo};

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
    /// Steps until an episode is cut off: Algorithm 1's trajectory length E (a trajectory
    /// starts at the first reset after E stored transitions).
    fn episode_length(&self) -> usize;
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

/// Runs whole episodes of Algorithm 1 until at least `steps` more transitions are stored, through
/// the one training loop ([`crate::training::Training`], as the learner node does, with one env
/// and no evaluation rounds): a trajectory (lines 3-6) starts at the first reset after every
/// E = [`Environment::episode_length`] stored transitions, then per step act, step, store,
/// update (lines 8-18). `on_episode` sees every finished episode; returning `false` stops after
/// it.
pub fn train<E: Environment>(
    agent: &mut SacEo,
    env: &mut E,
    steps: u64,
    mut on_episode: impl FnMut(&mut SacEo, &EpisodeSummary) -> bool,
) -> Result<(), Error> {
    let end = agent.counters().env_steps + steps;
    let episode_length = env.episode_length();
    let mut training = Training::with_agent(agent, EvalSchedule::NEVER, episode_length);
    let mut episode = 0_u32;
    while training.learned_steps() < end {
        let mut observation = env.reset();
        training.begin_episode(0, episode, observation.clone());
        let mut episode_return = 0.0;
        let mut length = 0;
        loop {
            let action = training
                .act()?
                .pop()
                .expect("the one env waits for its action")
                .action;
            let step = env.step(&action);
            let taken = EnvStep {
                env_id: 0,
                episode,
                step: u32::try_from(length).unwrap_or(u32::MAX),
                observation: &observation,
                action: &action,
                reward: f64::from(step.reward),
                next_observation: &step.observation,
                terminal: step.terminal,
                truncated: step.truncated,
            };
            match training.record(&taken) {
                Recorded::Learned => training.update_once(),
                // A rejected transition is counted and logged by the agent; the episode goes on.
                Recorded::Dropped => training.go_on_after_dropped(&taken),
                Recorded::Evaluated { .. } => unreachable!("no evaluation rounds"),
            }
            episode_return += step.reward;
            length += 1;
            observation = step.observation;
            if step.terminal || step.truncated {
                break;
            }
        }
        episode = episode.wrapping_add(1);
        let agent = training.agent_mut().expect("given");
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
