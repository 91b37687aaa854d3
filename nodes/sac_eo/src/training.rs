//! The one training loop of Algorithm 1 over any number of environments, whatever drives it:
//! [`crate::env::train`] in process, the learner node over DDS.
//!
//! The driver reports what happens (an episode begins, a step was taken, expert states
//! arrived) and asks for actions and updates; the loop decides everything else:
//!
//! - **Trajectories.** A trajectory (Algorithm 1 lines 3-6: models, delta_max, eps_k, the expert
//!   batch) starts at the first learning episode begun once the current one has E learned
//!   steps, E being the episode length, across all envs: with N envs in parallel the models
//!   still train once per E steps, not at every env's reset.
//! - **Evaluation rounds.** After every `interval_steps` learned steps, the next `episodes`
//!   episodes begun run the deterministic policy (tanh of the mean) and are not learned from.
//! - **Expert intake.** Expert trajectories that arrive before the agent exists wait for it;
//!   live expert states collect per expert episode until its terminal state.
//! - **Updates.** Every stored transition owes one update (`updates_per_step` SAC-EO updates
//!   inside the agent); the driver runs them when it likes with [`Training::update_once`].

use std::collections::{BTreeMap, HashMap, HashSet};
use std::ops::{Deref, DerefMut};
use std::path::{Path, PathBuf};

use crate::{Error, SacEo, ValidConfig};

/// When evaluation rounds run: after every `interval_steps` learned environment steps, the next
/// `episodes` episodes begun run the deterministic policy (tanh of the mean) and are not learned
/// from. Their mean return is the round's `eval_return`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EvalSchedule {
    /// 0: never.
    pub interval_steps: u64,
    pub episodes: u32,
}

impl EvalSchedule {
    /// No evaluation rounds.
    pub const NEVER: EvalSchedule = EvalSchedule {
        interval_steps: 0,
        episodes: 1,
    };

    /// The learned-step count at which the round after the one at `last` is due.
    fn after(&self, last: Option<u64>) -> u64 {
        match (self.interval_steps, last) {
            (0, _) => u64::MAX,
            (interval, None) => interval,
            (interval, Some(last)) => (last / interval + 1) * interval,
        }
    }
}

/// A completed evaluation round, with the agent's state when it completed.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalRound {
    /// Learned environment steps when the round began.
    pub env_steps: u64,
    pub updates: u64,
    pub returns: Vec<f64>,
    pub eps_k: f64,
    pub delta_max: f64,
    /// The models' median disagreement on their own data and on the expert's states
    /// (normalized units; [`crate::Diagnostics`]).
    pub reference_disagreement: f64,
    pub expert_disagreement: f64,
    /// The critics' agreement that weighted J_pi in the last update ([`crate::ActorLoss`]).
    pub critic_agreement: f64,
    /// The partner's share of the evaluation actions since the previous round was taken: 0 the
    /// eps_k actor's alone, 1 the partner's (`Actors::ChosenByReturn`: whichever is
    /// preferred; `Actors::ChosenByCritics`: between, state by state). NaN before any.
    pub partner_share: f64,
}

impl EvalRound {
    pub fn mean_return(&self) -> f64 {
        self.returns.iter().sum::<f64>() / self.returns.len() as f64
    }

    /// Population standard deviation of the episode returns.
    pub fn std_return(&self) -> f64 {
        let mean = self.mean_return();
        (self.returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / self.returns.len() as f64)
            .sqrt()
    }
}

/// One step an environment took: the action is the one applied, in [-1, 1]^act_dim.
#[derive(Debug, Clone, Copy)]
pub struct EnvStep<'a> {
    pub env_id: u32,
    pub episode: u32,
    pub step: u32,
    pub observation: &'a [f32],
    pub action: &'a [f32],
    pub reward: f64,
    pub next_observation: &'a [f32],
    /// A terminal state: no bootstrapping from it.
    pub terminal: bool,
    /// The episode was cut off: bootstrapping continues, but a new episode starts.
    pub truncated: bool,
}

/// What became of a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Recorded {
    /// Stored for learning.
    Learned,
    /// Part of an evaluation episode: only its reward counts, toward the evaluation return.
    Evaluated { episode_ended: bool },
    /// Not stored (no agent yet, or the agent rejected it).
    Dropped,
}

/// An action for an env that waited for one, in [-1, 1]^act_dim.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvAction {
    pub env_id: u32,
    pub episode: u32,
    pub step: u32,
    pub action: Vec<f32>,
}

/// A state an env waits in for its action.
#[derive(Debug, Clone)]
struct Waiting {
    episode: u32,
    step: u32,
    observation: Vec<f32>,
    /// An evaluation episode: the deterministic policy acts.
    deterministic: bool,
}

/// The loop's agent: its own, or one it drives for a while ([`crate::env::train`]).
enum Agent<'a> {
    Owned(Box<SacEo>),
    Borrowed(&'a mut SacEo),
}

impl Deref for Agent<'_> {
    type Target = SacEo;
    fn deref(&self) -> &SacEo {
        match self {
            Agent::Owned(agent) => agent,
            Agent::Borrowed(agent) => agent,
        }
    }
}

impl DerefMut for Agent<'_> {
    fn deref_mut(&mut self) -> &mut SacEo {
        match self {
            Agent::Owned(agent) => agent,
            Agent::Borrowed(agent) => agent,
        }
    }
}

/// The training loop: the agent (created at [`Training::start`], when the sizes are known, or
/// given by [`Training::resume`] or [`Training::with_agent`]), the envs waiting for actions, the
/// trajectory schedule, the evaluation rounds and the expert input.
pub struct Training<'a> {
    /// The configuration the agent is built with at `start` (none with an agent given).
    config: Option<ValidConfig>,
    agent: Option<Agent<'a>>,
    waiting: BTreeMap<u32, Waiting>,
    pending_updates: u64,
    /// Expert trajectories that arrived before the agent existed, with where they came from.
    pending_experts: Vec<(String, Vec<Vec<f32>>)>,
    /// Expert states of rejected trajectories (wrong size, NaN/inf) or never assembled.
    dropped_expert_states: u64,
    /// Live expert states of the current episode of each expert episode number.
    live_expert: BTreeMap<u32, Vec<Vec<f32>>>,
    /// `start` was called: until then a driver waits, even with a resumed agent.
    started: bool,
    evaluation: Evaluation,
    /// The agent's (evaluation actions, of them the partner's) when rounds were last taken.
    evaluation_actions_taken: (u64, u64),
    /// Every env id an episode began on.
    envs_seen: HashSet<u32>,
    /// Algorithm 1's trajectory length E: the episode length.
    trajectory_length: u64,
    /// Steps learned from since the current trajectory began (none began yet: `None`).
    steps_in_trajectory: Option<u64>,
}

impl<'a> Training<'a> {
    /// A loop whose agent is built from `config` at [`Training::start`].
    pub fn new(config: ValidConfig, schedule: EvalSchedule) -> Self {
        Self::build(Some(config), schedule)
    }

    fn build(config: Option<ValidConfig>, schedule: EvalSchedule) -> Self {
        Self {
            config,
            agent: None,
            waiting: BTreeMap::new(),
            pending_updates: 0,
            pending_experts: Vec::new(),
            dropped_expert_states: 0,
            live_expert: BTreeMap::new(),
            started: false,
            evaluation: Evaluation::new(schedule),
            evaluation_actions_taken: (0, 0),
            envs_seen: HashSet::new(),
            trajectory_length: 1,
            steps_in_trajectory: None,
        }
    }

    /// A loop around an existing agent that has not learned under this loop yet (the in-process
    /// [`crate::env::train`]): started, with E = `episode_length`.
    pub fn with_agent(agent: &'a mut SacEo, schedule: EvalSchedule, episode_length: usize) -> Self {
        let mut training = Self::build(None, schedule);
        training.evaluation_actions_taken = agent.counters().evaluation_actions();
        training.agent = Some(Agent::Borrowed(agent));
        training.started = true;
        training.trajectory_length = (episode_length as u64).max(1);
        training
    }

    /// Continues with an agent loaded from a checkpoint (its sizes bind [`Training::check_sizes`]),
    /// whose run last completed an evaluation round, as (learned steps, mean return), if any.
    pub fn resume(&mut self, agent: SacEo, last_evaluated: Option<(u64, f64)>) {
        self.evaluation.next_at = self
            .evaluation
            .schedule
            .after(last_evaluated.map(|(steps, _)| steps));
        if let Some((_, mean_return)) = last_evaluated {
            self.evaluation.last_mean_return = mean_return;
        }
        self.config = None;
        self.evaluation_actions_taken = agent.counters().evaluation_actions();
        self.agent = Some(Agent::Owned(Box::new(agent)));
        self.add_pending_experts();
    }

    /// The (observation, action) sizes of the agent, once there is one.
    pub fn sizes(&self) -> Option<(usize, usize)> {
        self.agent
            .as_ref()
            .map(|agent| (agent.obs_dim(), agent.act_dim()))
    }

    /// Environments of these sizes can join: none other than the agent was built for.
    pub fn check_sizes(&self, obs_dim: usize, act_dim: usize) -> Result<(), String> {
        match self.sizes() {
            Some(sizes) if sizes != (obs_dim, act_dim) => Err(format!(
                "observation/action sizes {obs_dim}/{act_dim}, the agent was built for {}/{}",
                sizes.0, sizes.1
            )),
            _ => Ok(()),
        }
    }

    /// Environments of these sizes and episode length (Algorithm 1's E) are there: builds the
    /// agent the first time.
    pub fn start(
        &mut self,
        obs_dim: usize,
        act_dim: usize,
        episode_length: usize,
    ) -> Result<(), Error> {
        self.started = true;
        self.trajectory_length = (episode_length as u64).max(1);
        if self.agent.is_some() {
            return Ok(());
        }
        // Kept until an agent is built: a start that failed (sizes it cannot take) can be tried
        // again with other sizes.
        let config = self
            .config
            .clone()
            .expect("a loop without an agent has its config");
        self.agent = Some(Agent::Owned(Box::new(SacEo::with_config(
            config, obs_dim, act_dim,
        )?)));
        self.config = None;
        self.add_pending_experts();
        Ok(())
    }

    pub fn agent(&self) -> Option<&SacEo> {
        self.agent.as_deref()
    }

    pub(crate) fn agent_mut(&mut self) -> Option<&mut SacEo> {
        self.agent.as_deref_mut()
    }

    /// "waiting_for_spec" until started with an agent, "evaluating" while no env learns,
    /// "collecting" until the agent updates, then "training".
    pub fn phase(&self) -> &'static str {
        match &self.agent {
            _ if !self.started => "waiting_for_spec",
            None => "waiting_for_spec",
            // Only while no env learns: one evaluating env among several is still training.
            Some(_)
                if !self.evaluation.running.is_empty()
                    && self.evaluation.running.len() >= self.envs_seen.len() =>
            {
                "evaluating"
            }
            Some(agent) if !agent.ready_to_update() => "collecting",
            Some(_) => "training",
        }
    }

    fn add_pending_experts(&mut self) {
        for (source, trajectory) in std::mem::take(&mut self.pending_experts) {
            self.add_expert_trajectory(&source, trajectory);
        }
    }

    /// Adds an expert trajectory from `source` (a bag, or a live topic and expert episode) to
    /// D^e, kept until the agent exists. One of the wrong state size or with NaN/inf is rejected
    /// with a warning naming its source and the agent's reason, and its states are counted.
    pub fn add_expert_trajectory(&mut self, source: &str, trajectory: Vec<Vec<f32>>) {
        let Some(agent) = &mut self.agent else {
            self.pending_experts.push((source.to_owned(), trajectory));
            return;
        };
        if let Err(error) = agent.add_expert_trajectory(&trajectory) {
            self.dropped_expert_states += trajectory.len() as u64;
            tracing::warn!(
                "expert trajectory of {} states from {source} rejected: {error}",
                trajectory.len()
            );
        }
    }

    /// Counts expert samples that never became states in `dropped_expert_states`.
    pub fn count_dropped_expert_states(&mut self, count: u64) {
        self.dropped_expert_states += count;
    }

    /// Expert states rejected or never assembled so far.
    pub fn dropped_expert_states(&self) -> u64 {
        self.dropped_expert_states
    }

    /// Collects a live expert state of expert episode `episode`; a terminal state completes the
    /// episode's trajectory, which is added with source "`source_prefix` expert episode N".
    pub fn add_expert_state(
        &mut self,
        source_prefix: &str,
        episode: u32,
        state: Vec<f32>,
        terminal: bool,
    ) {
        self.live_expert.entry(episode).or_default().push(state);
        if terminal {
            let trajectory = self.live_expert.remove(&episode).unwrap_or_default();
            let source = format!("{source_prefix} expert episode {episode}");
            self.add_expert_trajectory(&source, trajectory);
        }
    }

    /// Live expert episodes whose terminal state has not arrived: (episode, states so far).
    /// They are not in D^e (nor in a checkpoint) until it does.
    pub fn incomplete_expert_episodes(&self) -> Vec<(u32, usize)> {
        self.live_expert
            .iter()
            .map(|(episode, states)| (*episode, states.len()))
            .collect()
    }

    /// Episode `episode` of env `env_id` began at `observation`: the env waits for step 0, and
    /// either an evaluation episode begins (one of a due round) or a learning one, which starts
    /// a trajectory once the current one has its E steps. Nothing happens without an agent.
    pub fn begin_episode(&mut self, env_id: u32, episode: u32, observation: Vec<f32>) {
        let Some(agent) = &mut self.agent else {
            return;
        };
        self.envs_seen.insert(env_id);
        let evaluate = self
            .evaluation
            .begin_episode(agent.counters().env_steps, env_id, episode);
        if !evaluate
            && self
                .steps_in_trajectory
                .is_none_or(|steps| steps >= self.trajectory_length)
        {
            agent.start_trajectory();
            self.steps_in_trajectory = Some(0);
        }
        self.waiting.insert(
            env_id,
            Waiting {
                episode,
                step: 0,
                observation,
                deterministic: evaluate,
            },
        );
    }

    /// Waits for the step after `step` unless its episode ended. The next episode's first
    /// observation may have come first: it keeps its waiting state.
    fn advance(&mut self, step: &EnvStep, deterministic: bool) {
        if step.terminal || step.truncated {
            if self
                .waiting
                .get(&step.env_id)
                .is_some_and(|waiting| waiting.episode == step.episode)
            {
                self.waiting.remove(&step.env_id);
            }
            return;
        }
        self.waiting.insert(
            step.env_id,
            Waiting {
                episode: step.episode,
                step: step.step.saturating_add(1),
                observation: step.next_observation.to_vec(),
                deterministic,
            },
        );
    }

    /// A step taken: stored in the agent's buffers with one update owed (or counted toward its
    /// evaluation episode's return), and the env waits for the next step.
    pub fn record(&mut self, step: &EnvStep) -> Recorded {
        let Some(agent) = &mut self.agent else {
            return Recorded::Dropped;
        };
        let ended = step.terminal || step.truncated;
        if self.evaluation.record(step) {
            self.advance(step, true);
            return Recorded::Evaluated {
                episode_ended: ended,
            };
        }
        let stored = agent.store_transition(&crate::Transition {
            observation: step.observation,
            action: step.action,
            reward: step.reward as f32,
            next_observation: step.next_observation,
            terminal: step.terminal,
        });
        if let Err(error) = stored {
            tracing::warn!(
                "transition of env {} episode {} step {} not stored: {error}",
                step.env_id,
                step.episode,
                step.step
            );
            return Recorded::Dropped;
        }
        self.pending_updates += 1;
        if let Some(steps) = &mut self.steps_in_trajectory {
            *steps += 1;
        }
        self.advance(step, false);
        Recorded::Learned
    }

    /// A dropped step (see [`Training::record`]) that its env goes on from: the env waits for
    /// the next step's action all the same.
    pub fn go_on_after_dropped(&mut self, step: &EnvStep) {
        self.advance(step, false);
    }

    /// One batched inference per kind (sampled actions for learning, tanh(mean) for
    /// evaluation) for every waiting env, by env id; the envs no longer wait afterwards.
    pub fn act(&mut self) -> Result<Vec<EnvAction>, Error> {
        let Some(agent) = &mut self.agent else {
            return Ok(Vec::new());
        };
        if self.waiting.is_empty() {
            return Ok(Vec::new());
        }
        let waiting = std::mem::take(&mut self.waiting);
        let act_dim = agent.act_dim();
        let mut actions = Vec::with_capacity(waiting.len());
        for deterministic in [false, true] {
            let batch: Vec<(&u32, &Waiting)> = waiting
                .iter()
                .filter(|(_, state)| state.deterministic == deterministic)
                .collect();
            if batch.is_empty() {
                continue;
            }
            let observations: Vec<f32> = batch
                .iter()
                .flat_map(|(_, state)| state.observation.iter().copied())
                .collect();
            let mut normalized = vec![0.0_f32; batch.len() * act_dim];
            agent.act(&observations, deterministic, &mut normalized)?;
            for ((env_id, state), row) in batch.iter().zip(normalized.chunks(act_dim)) {
                actions.push(EnvAction {
                    env_id: **env_id,
                    episode: state.episode,
                    step: state.step,
                    action: row.to_vec(),
                });
            }
        }
        Ok(actions)
    }

    pub fn pending_updates(&self) -> u64 {
        self.pending_updates
    }

    /// The updates owed for one environment step (`updates_per_step` of them, once D holds
    /// `learning_starts` transitions).
    pub fn update_once(&mut self) {
        if let Some(agent) = &mut self.agent {
            agent.update();
        }
        self.pending_updates = self.pending_updates.saturating_sub(1);
    }

    /// Writes a checkpoint (when there is an agent) and says where. It is written beside `dir`
    /// first and then takes its place, so a run killed while saving keeps its last checkpoint.
    pub fn save(&mut self, dir: &Path, with_replay: bool) -> Result<Option<PathBuf>, Error> {
        let Some(agent) = &mut self.agent else {
            return Ok(None);
        };
        let partial = dir.with_extension("partial");
        let io = |path: &Path| {
            let path = path.to_owned();
            move |source| Error::Io { path, source }
        };
        if partial.exists() {
            std::fs::remove_dir_all(&partial).map_err(io(&partial))?;
        }
        agent.save(&partial, with_replay)?;
        if dir.exists() {
            std::fs::remove_dir_all(dir).map_err(io(dir))?;
        }
        std::fs::rename(&partial, dir).map_err(io(dir))?;
        Ok(Some(dir.to_owned()))
    }

    /// Environment steps learned from (0 before the agent exists).
    pub fn learned_steps(&self) -> u64 {
        self.agent
            .as_ref()
            .map_or(0, |agent| agent.counters().env_steps)
    }

    /// An evaluation round is due or under way: a run that reached its step budget waits for it.
    pub fn evaluation_pending(&self) -> bool {
        self.evaluation.pending(self.learned_steps())
    }

    /// The mean return of the last completed evaluation round (NaN before the first).
    pub fn last_eval_return(&self) -> f64 {
        self.evaluation.last_mean_return
    }

    /// The evaluation rounds completed since the last call, oldest first.
    pub fn take_evaluations(&mut self) -> Vec<EvalRound> {
        let completed = std::mem::take(&mut self.evaluation.completed);
        if completed.is_empty() {
            // The evaluation actions since the last taken rounds count toward the next ones.
            return Vec::new();
        }
        let diagnostics = self.agent().map(SacEo::diagnostics);
        let partner_share = diagnostics.as_ref().map_or(f64::NAN, |d| {
            let now = d.counters.evaluation_actions();
            let (before, before_partner) =
                std::mem::replace(&mut self.evaluation_actions_taken, now);
            (now.1 - before_partner) as f64 / (now.0 - before) as f64
        });
        completed
            .into_iter()
            .map(|(env_steps, returns)| EvalRound {
                env_steps,
                updates: diagnostics.as_ref().map_or(0, |d| d.counters.updates),
                returns,
                eps_k: diagnostics
                    .as_ref()
                    .map_or(f64::NAN, |d| f64::from(d.eps_k)),
                delta_max: diagnostics
                    .as_ref()
                    .map_or(f64::NAN, |d| f64::from(d.delta_max)),
                reference_disagreement: diagnostics
                    .as_ref()
                    .map_or(f64::NAN, |d| f64::from(d.reference_disagreement)),
                expert_disagreement: diagnostics
                    .as_ref()
                    .map_or(f64::NAN, |d| f64::from(d.expert_disagreement)),
                critic_agreement: diagnostics
                    .as_ref()
                    .map_or(f64::NAN, |d| f64::from(d.actor.critic_agreement)),
                partner_share,
            })
            .collect()
    }
}

/// The evaluation rounds of a run: which is due, which episodes belong to the one under way.
#[derive(Debug)]
struct Evaluation {
    schedule: EvalSchedule,
    /// Learned steps at which the next round is due.
    next_at: u64,
    /// The round under way: learned steps when it began, and its episodes yet to begin.
    round: Option<(u64, u32)>,
    returns: Vec<f64>,
    /// Env id -> (episode, return so far) of the evaluation episodes running.
    running: HashMap<u32, (u32, f64)>,
    /// Completed rounds not taken yet: (learned steps when each began, its episode returns).
    completed: Vec<(u64, Vec<f64>)>,
    last_mean_return: f64,
}

impl Evaluation {
    fn new(schedule: EvalSchedule) -> Self {
        Self {
            schedule,
            next_at: schedule.after(None),
            round: None,
            returns: Vec::new(),
            running: HashMap::new(),
            completed: Vec::new(),
            last_mean_return: f64::NAN,
        }
    }

    fn pending(&self, learned_steps: u64) -> bool {
        self.round.is_some() || learned_steps >= self.next_at
    }

    /// Whether the episode that begins is an evaluation episode.
    fn begin_episode(&mut self, learned_steps: u64, env_id: u32, episode: u32) -> bool {
        // An evaluation episode that never ended (its driver restarted) is run again.
        if self.running.remove(&env_id).is_some() {
            if let Some((_, to_begin)) = &mut self.round {
                *to_begin += 1;
            }
        }
        if self.round.is_none() && learned_steps >= self.next_at {
            self.round = Some((learned_steps, self.schedule.episodes));
            self.next_at = self.schedule.after(Some(learned_steps));
        }
        let Some((_, to_begin)) = &mut self.round else {
            return false;
        };
        if *to_begin == 0 {
            return false;
        }
        *to_begin -= 1;
        self.running.insert(env_id, (episode, 0.0));
        true
    }

    /// Counts `step` toward its evaluation episode; false when it is not part of one.
    fn record(&mut self, step: &EnvStep) -> bool {
        let Some((episode, total)) = self.running.get_mut(&step.env_id) else {
            return false;
        };
        if *episode != step.episode {
            return false;
        }
        *total += step.reward;
        if step.terminal || step.truncated {
            self.returns.push(*total);
            self.running.remove(&step.env_id);
            if let Some((env_steps, _)) = self
                .round
                .filter(|_| self.returns.len() == self.schedule.episodes as usize)
            {
                let returns = std::mem::take(&mut self.returns);
                self.last_mean_return = returns.iter().sum::<f64>() / returns.len() as f64;
                self.completed.push((env_steps, returns));
                self.round = None;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SacEoConfig;

    const OBSERVATION: [f32; 2] = [0.0, 0.0];
    const NEXT: [f32; 2] = [0.1, 0.0];

    fn step(episode: u32, step: u32, reward: f64, ended: bool) -> EnvStep<'static> {
        EnvStep {
            env_id: 0,
            episode,
            step,
            observation: &OBSERVATION,
            action: &[0.5],
            reward,
            next_observation: &NEXT,
            terminal: false,
            truncated: ended,
        }
    }

    #[test]
    fn evaluation_episodes_are_not_learned_from() {
        let schedule = EvalSchedule {
            interval_steps: 3,
            episodes: 1,
        };
        let mut training = Training::new(SacEoConfig::default().validated().unwrap(), schedule);
        assert_eq!(training.phase(), "waiting_for_spec");
        training.start(2, 1, 3).unwrap();
        training.begin_episode(0, 0, OBSERVATION.to_vec());
        for index in 0..3 {
            assert_eq!(training.act().unwrap().len(), 1);
            let recorded = training.record(&step(0, index, 1.0, index == 2));
            assert_eq!(recorded, Recorded::Learned);
        }
        assert!(training.act().unwrap().is_empty(), "the episode ended");
        assert!(training.evaluation_pending());
        training.begin_episode(0, 1, OBSERVATION.to_vec());
        assert_eq!(training.phase(), "evaluating");
        for index in 0..3 {
            assert_eq!(training.act().unwrap()[0].step, index);
            let recorded = training.record(&step(1, index, 2.0, index == 2));
            assert_eq!(
                recorded,
                Recorded::Evaluated {
                    episode_ended: index == 2
                }
            );
        }
        assert_eq!(training.learned_steps(), 3);
        assert_eq!(training.pending_updates(), 3);
        assert!(!training.evaluation_pending());
        let rounds = training.take_evaluations();
        assert_eq!(rounds.len(), 1);
        assert_eq!(
            (rounds[0].env_steps, &rounds[0].returns[..]),
            (3, &[6.0][..])
        );
        assert_eq!(training.last_eval_return(), 6.0);
        assert_eq!(
            training.agent().unwrap().counters().trajectories,
            1,
            "an evaluation episode starts no trajectory"
        );
    }

    #[test]
    fn a_trajectory_starts_after_e_learned_steps_not_at_every_reset() {
        let mut training = Training::new(
            SacEoConfig::default().validated().unwrap(),
            EvalSchedule::NEVER,
        );
        training.start(2, 1, 3).unwrap();
        let trajectories = |training: &Training| training.agent().unwrap().counters().trajectories;
        // Episodes of one step each, E = 3.
        for episode in 0..4 {
            training.begin_episode(0, episode, OBSERVATION.to_vec());
            assert_eq!(trajectories(&training), 1 + u64::from(episode) / 3);
            training.act().unwrap();
            training.record(&step(episode, 0, 0.0, true));
        }
    }
}
