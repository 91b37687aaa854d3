//! The node's side of the training loop: accepted messages in, actions out. The loop itself
//! (trajectories, evaluation rounds, expert intake, updates) is `sac_eo::training`; this adapts
//! it to the topics' types (f64 values, actions in the env's bounds) and adds the update rate of
//! the status.

use std::path::{Path, PathBuf};
use std::time::Instant;

use sac_eo::training::{EnvStep, EvalRound, EvalSchedule, Recorded, Training};
use sac_eo::{SacEo, ValidConfig};
use sac_eo_msgs::{Action, EnvSpec, ExpertState, Header, LearnerStatus, Observation, Transition};

use crate::dds;

/// The action the core works with, in [-1, 1], from one in the env's bounds (what a Transition
/// carries: the action the simulator applied, perhaps a fallback).
pub fn normalized_action(applied: &[f64], spec: &EnvSpec) -> Vec<f32> {
    applied
        .iter()
        .zip(spec.action_low.iter().zip(&spec.action_high))
        .map(|(value, (low, high))| {
            let width = high - low;
            if width > 0.0 {
                ((2.0 * (value - low) / width - 1.0).clamp(-1.0, 1.0)) as f32
            } else {
                0.0
            }
        })
        .collect()
}

/// An action in the env's bounds from one in [-1, 1].
pub fn scaled_action(normalized: &[f32], spec: &EnvSpec) -> Vec<f64> {
    normalized
        .iter()
        .zip(spec.action_low.iter().zip(&spec.action_high))
        .map(|(value, (low, high))| low + (f64::from(*value) + 1.0) * 0.5 * (high - low))
        .collect()
}

fn to_f32(values: &[f64]) -> Vec<f32> {
    values.iter().map(|&value| value as f32).collect()
}

/// The SAC-EO training loop behind the node, fed with accepted inputs only. Its agent is created
/// at the first EnvSpec, when the observation and action sizes are known.
pub struct Core {
    training: Training<'static>,
    rate_window: (Instant, u64),
    updates_per_s: f64,
}

impl Core {
    /// The loop of a config validated with the node's parameters (`LearnerParams::sac`).
    pub fn new(config: ValidConfig, schedule: EvalSchedule) -> Self {
        Self {
            training: Training::new(config, schedule),
            rate_window: (Instant::now(), 0),
            updates_per_s: 0.0,
        }
    }

    /// Continues with an agent loaded from a checkpoint (its sizes bind the EnvSpecs), whose
    /// run last completed an evaluation round, as (learned steps, mean return), if any.
    pub fn resume(&mut self, agent: SacEo, last_evaluated: Option<(u64, f64)>) {
        self.rate_window = (Instant::now(), agent.counters().updates);
        self.training.resume(agent, last_evaluated);
    }

    /// A restarted or additional bridge must simulate the sizes the agent was built for.
    pub fn check_spec(&self, spec: &EnvSpec) -> Result<(), String> {
        self.training
            .check_sizes(spec.observation_size as usize, spec.action_size as usize)
            .map_err(|problem| {
                format!("EnvSpec of bridge {:?} rejected: {problem}", spec.bridge_id)
            })
    }

    /// Builds the agent at the first accepted EnvSpec; its episode length is the trajectory
    /// length E.
    pub fn start(&mut self, spec: &EnvSpec) -> anyhow::Result<()> {
        self.training.start(
            spec.observation_size as usize,
            spec.action_size as usize,
            spec.episode_length as usize,
        )?;
        Ok(())
    }

    pub fn agent(&self) -> Option<&SacEo> {
        self.training.agent()
    }

    pub fn phase(&self) -> &'static str {
        self.training.phase()
    }

    /// Adds an expert trajectory from `source` (a bag, or a live topic and expert episode) to
    /// D^e, kept until the agent exists; a rejected one is logged and its states counted.
    pub fn add_expert_trajectory(&mut self, source: &str, trajectory: Vec<Vec<f32>>) {
        self.training.add_expert_trajectory(source, trajectory);
    }

    /// Counts expert samples that never became states (live input through a mapping file:
    /// undecodable, or not fitting the mapping) in `dropped_expert_states`.
    pub fn count_dropped_expert_states(&mut self, count: u64) {
        self.training.count_dropped_expert_states(count);
    }

    /// Collects live expert states; a terminal state completes its episode's trajectory.
    pub fn add_expert_state(&mut self, state: ExpertState) {
        self.training.add_expert_state(
            dds::EXPERT_STATE.name,
            state.episode,
            to_f32(&state.state),
            state.terminal,
        );
    }

    /// Live expert episodes whose terminal state has not arrived: (episode, states so far).
    /// They are not in D^e (nor in a checkpoint) until it does.
    pub fn incomplete_expert_episodes(&self) -> Vec<(u32, usize)> {
        self.training.incomplete_expert_episodes()
    }

    /// An accepted first observation: the env waits for step 0 (see `Training::begin_episode`).
    pub fn begin_episode(&mut self, observation: &Observation) {
        self.training.begin_episode(
            observation.env_id,
            observation.episode,
            to_f32(&observation.observation),
        );
    }

    /// An accepted transition: stored with one update owed, or counted toward its evaluation
    /// episode's return; the env waits for the next step.
    pub fn record(&mut self, transition: &Transition, spec: &EnvSpec) -> Recorded {
        if self.training.agent().is_none() {
            return Recorded::Dropped;
        }
        let observation = to_f32(&transition.observation);
        let action = normalized_action(&transition.action, spec);
        let next_observation = to_f32(&transition.next_observation);
        self.training.record(&EnvStep {
            env_id: transition.env_id,
            episode: transition.episode,
            step: transition.step,
            observation: &observation,
            action: &action,
            reward: transition.reward,
            next_observation: &next_observation,
            terminal: transition.terminal,
            truncated: transition.truncated,
        })
    }

    /// One batched inference for every waiting env; the envs no longer wait afterwards.
    pub fn act(&mut self, spec_of: impl Fn(u32) -> Option<EnvSpec>) -> anyhow::Result<Vec<Action>> {
        Ok(self
            .training
            .act()?
            .into_iter()
            .filter_map(|action| {
                let spec = spec_of(action.env_id)?;
                Some(Action {
                    header: Header::now(),
                    env_id: action.env_id,
                    episode: action.episode,
                    step: action.step,
                    action: scaled_action(&action.action, &spec),
                })
            })
            .collect())
    }

    pub fn pending_updates(&self) -> u64 {
        self.training.pending_updates()
    }

    /// The updates owed for one environment step (`updates_per_step` of them, once D holds
    /// `learning_starts` transitions).
    pub fn update_once(&mut self) {
        self.training.update_once();
    }

    /// The status with the agent's diagnostics filled in.
    pub fn fill(&mut self, mut status: LearnerStatus) -> LearnerStatus {
        status.dropped_expert_states = self.training.dropped_expert_states();
        let Some(agent) = self.training.agent() else {
            return status;
        };
        let diagnostics = agent.diagnostics();
        let updates = diagnostics.counters.updates;
        let now = Instant::now();
        let (since, updates_then) = self.rate_window;
        let elapsed = now.duration_since(since).as_secs_f64();
        if elapsed > 0.0 {
            self.updates_per_s = updates.saturating_sub(updates_then) as f64 / elapsed;
            self.rate_window = (now, updates);
        }
        status.updates = updates;
        status.updates_per_s = self.updates_per_s;
        status.last_eval_return = self.training.last_eval_return();
        status.eps_k = f64::from(diagnostics.eps_k);
        status.delta_max = f64::from(diagnostics.delta_max);
        status.alpha = f64::from(diagnostics.alpha);
        status.expert_states = u32::try_from(diagnostics.expert_states).unwrap_or(u32::MAX);
        if updates > 0 {
            let mean = |pair: [f32; 2]| f64::from(pair[0] + pair[1]) / 2.0;
            status.critic_loss = mean(diagnostics.critic_loss);
            status.actor_loss = f64::from(diagnostics.actor.total);
            status.model_loss = mean(diagnostics.model_nll);
            let [j_pi_pull, expert_pull] = diagnostics.actor.action_gradient;
            status.j_pi_action_gradient = f64::from(j_pi_pull);
            status.expert_action_gradient = f64::from(expert_pull);
        }
        status
    }

    /// Writes a checkpoint (when there is an agent) and says where; written beside `dir` first,
    /// so a run killed while saving keeps its last checkpoint.
    pub fn save(&mut self, dir: &Path, with_replay: bool) -> anyhow::Result<Option<PathBuf>> {
        Ok(self.training.save(dir, with_replay)?)
    }

    /// Environment steps learned from (0 before the agent exists).
    pub fn learned_steps(&self) -> u64 {
        self.training.learned_steps()
    }

    /// An evaluation round is due or under way: a run that reached its step budget waits for it.
    pub fn evaluation_pending(&self) -> bool {
        self.training.evaluation_pending()
    }

    /// The evaluation rounds completed since the last call, oldest first.
    pub fn take_evaluations(&mut self) -> Vec<EvalRound> {
        self.training.take_evaluations()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actions_map_between_the_bounds_and_the_unit_box() {
        let spec = EnvSpec {
            action_low: vec![-2.0, 0.0, 1.0],
            action_high: vec![2.0, 10.0, 1.0],
            ..EnvSpec::default()
        };
        assert_eq!(
            scaled_action(&[-1.0, 1.0, 0.3], &spec),
            vec![-2.0, 10.0, 1.0]
        );
        assert_eq!(
            normalized_action(&[1.0, 2.5, 1.0], &spec),
            vec![0.5, -0.5, 0.0]
        );
        assert_eq!(
            normalized_action(&[9.0, -1.0, 1.0], &spec),
            vec![1.0, -1.0, 0.0],
            "clamped"
        );
    }

    fn core_without_evaluations() -> Core {
        Core::new(
            sac_eo::SacEoConfig::default().validated().unwrap(),
            EvalSchedule {
                interval_steps: 0,
                episodes: 1,
            },
        )
    }

    /// Envs with a 2-float observation, a 1-float action and episodes of 3 steps.
    fn three_step_spec(num_envs: u32) -> EnvSpec {
        EnvSpec {
            num_envs,
            observation_size: 2,
            action_size: 1,
            action_low: vec![-1.0],
            action_high: vec![1.0],
            episode_length: 3,
            ..EnvSpec::default()
        }
    }

    #[test]
    fn live_expert_episodes_enter_d_e_at_their_terminal_state() {
        let mut core = core_without_evaluations();
        let state = |episode, step, terminal| ExpertState {
            episode,
            step,
            state: vec![f64::from(step), 0.5],
            terminal,
            ..ExpertState::default()
        };
        // Two episodes interleaved, before any bridge's EnvSpec: the complete one waits for the agent.
        for step in 0..3 {
            core.add_expert_state(state(4, step, step == 2));
            core.add_expert_state(state(5, step, false));
        }
        assert_eq!(core.incomplete_expert_episodes(), [(5, 3)]);
        core.start(&three_step_spec(1)).unwrap();
        let expert_states = |core: &Core| core.agent().unwrap().diagnostics().expert_states;
        assert_eq!(expert_states(&core), 3);
        core.add_expert_state(state(5, 3, true));
        assert_eq!(expert_states(&core), 7);
        assert!(core.incomplete_expert_episodes().is_empty());
    }

    #[test]
    fn a_trajectory_spans_the_episode_length_whatever_the_number_of_envs() {
        let spec = three_step_spec(2);
        let mut core = core_without_evaluations();
        core.start(&spec).unwrap();
        let trajectories = |core: &Core| core.agent().unwrap().counters().trajectories;
        let reset = |env_id, episode| Observation {
            env_id,
            episode,
            observation: vec![0.0, 0.0],
            ..Observation::default()
        };
        let step = |env_id, step| Transition {
            env_id,
            step,
            observation: vec![0.0, 0.0],
            action: vec![0.5],
            next_observation: vec![0.1, 0.0],
            truncated: step == 2,
            ..Transition::default()
        };
        core.begin_episode(&reset(0, 0));
        core.begin_episode(&reset(1, 0));
        assert_eq!(
            trajectories(&core),
            1,
            "both envs' first episodes share one trajectory"
        );
        core.record(&step(0, 0), &spec);
        core.record(&step(1, 0), &spec);
        core.begin_episode(&reset(0, 1));
        assert_eq!(trajectories(&core), 1, "2 of E = 3 steps so far");
        core.record(&step(1, 1), &spec);
        core.begin_episode(&reset(1, 1));
        assert_eq!(
            trajectories(&core),
            2,
            "E steps learned from: the next trajectory"
        );
    }
}
