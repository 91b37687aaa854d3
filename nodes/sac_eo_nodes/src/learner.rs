//! The learner node's own parameters and the bookkeeping behind its status topic. The learning
//! itself belongs to the `sac_eo` core crate; this is the node around it.

use std::collections::{BTreeMap, HashMap};
use std::net::IpAddr;
use std::path::{Path, PathBuf};
use std::time::Instant;

use sac_eo::{SacEo, SacEoConfig};
use sac_eo_msgs::{Action, EnvSpec, ExpertState, Header, LearnerStatus, Observation, Transition};

use crate::dds::{self, DdsError, DdsOptions};
use crate::inputs::DropCounters;
use crate::ros_args::{ParamError, ParamValue, Parameters};

/// The node name `ros2 run` gives it unless `-r __node:=` says otherwise.
pub const NODE_NAME: &str = "learner";

pub const DOMAIN_ID: &str = "domain_id";
pub const DDS_NETWORKS: &str = "dds_networks";
pub const RUN_DIR: &str = "run_dir";
pub const STATUS_RATE_HZ: &str = "status_rate_hz";
pub const EXPERT_BAG: &str = "expert_bag";
pub const EXPERT_MAPPING: &str = "expert_mapping";
/// Folders of `.msg`/`.srv` definitions for the expert bag's types (`bag --msg-path`): a string
/// list, or one string of `:`-separated folders; searched before `AMENT_PREFIX_PATH`.
pub const EXPERT_MSG_PATH: &str = "expert_msg_path";
pub const EXPERT_TOPIC: &str = "expert_topic";
/// A mapping file (the `expert_mapping` format) whose topics are read live as expert input.
pub const EXPERT_LIVE_MAPPING: &str = "expert_live_mapping";
pub const CHECKPOINT_WITH_REPLAY: &str = "checkpoint_with_replay";
pub const MAX_ENV_STEPS: &str = "max_env_steps";
pub const EVAL_INTERVAL_STEPS: &str = "eval_interval_steps";
pub const EVAL_EPISODES: &str = "eval_episodes";
pub const CHECKPOINT_INTERVAL_STEPS: &str = "checkpoint_interval_steps";
/// `sac.<field>` sets field `<field>` of the core's `SacEoConfig` (e.g. `sac.beta`,
/// `sac.batch_size`); the core checks names and types.
pub const SAC_PREFIX: &str = "sac.";

/// Every parameter the node reads besides `sac.*`; any other name is an error.
pub const PARAMETERS: &[&str] = &[
    DOMAIN_ID,
    DDS_NETWORKS,
    RUN_DIR,
    STATUS_RATE_HZ,
    EXPERT_BAG,
    EXPERT_MAPPING,
    EXPERT_MSG_PATH,
    EXPERT_TOPIC,
    EXPERT_LIVE_MAPPING,
    CHECKPOINT_WITH_REPLAY,
    CHECKPOINT_INTERVAL_STEPS,
    EVAL_INTERVAL_STEPS,
    EVAL_EPISODES,
    MAX_ENV_STEPS,
];

#[derive(Debug, Clone, PartialEq)]
pub struct LearnerParams {
    /// DDS domain; unset means `ROS_DOMAIN_ID` (else 0).
    pub domain_id: Option<u16>,
    /// Interfaces DDS may use; unset means `SAC_EO_DDS_NETWORKS` (else 127.0.0.1).
    pub dds_networks: Option<Vec<IpAddr>>,
    /// Where checkpoints, the parameters used and metrics go.
    pub run_dir: PathBuf,
    /// Status messages per second (one is also published after every episode).
    pub status_rate_hz: f64,
    /// Expert states from a bag, selected by a mapping file (both or neither).
    pub expert_bag: Option<(PathBuf, PathBuf)>,
    /// Where the expert bag's definitions are looked for before `AMENT_PREFIX_PATH` and the
    /// built-in store (`bag --msg-path`).
    pub expert_msg_path: Vec<PathBuf>,
    /// Collect expert trajectories from the live `/expert/state` topic.
    pub expert_topic: bool,
    /// Expert trajectories from live topics of any type, selected by this mapping file (its
    /// definitions looked up like the bag's, `expert_msg_path` first).
    pub expert_live_mapping: Option<PathBuf>,
    /// Checkpoints include the replay buffers (an exact resume) or only the networks.
    pub checkpoint_with_replay: bool,
    /// Also write a checkpoint at the first episode end after every this many learned steps
    /// (0: only when the run stops).
    pub checkpoint_interval_steps: u64,
    /// When evaluation rounds run.
    pub evaluation: EvalSchedule,
    /// Stop (checkpoint, summary, exit 0) once this many environment steps were learned from
    /// (0: run until SIGINT/SIGTERM).
    pub max_env_steps: u64,
    /// The SAC-EO configuration: the core's defaults overridden by `sac.*`.
    pub sac: sac_eo::SacEoConfig,
    /// The `sac.*` parameters as given, to write them back into `params.yaml`.
    sac_parameters: Vec<(String, ParamValue)>,
}

fn bad(parameters: &Parameters, name: &str, reason: String) -> ParamError {
    ParamError::BadValue {
        name: name.to_owned(),
        origin: parameters.origin(name).unwrap_or("default").to_owned(),
        reason,
    }
}

impl LearnerParams {
    /// Reads the node's parameters; `default_run_dir` is used when `run_dir` is not given.
    pub fn from_parameters(
        parameters: &Parameters,
        default_run_dir: PathBuf,
    ) -> Result<Self, ParamError> {
        parameters.reject_unknown(PARAMETERS, &[SAC_PREFIX])?;
        let domain_id = parameters
            .u64(DOMAIN_ID)?
            .map(|value| {
                u16::try_from(value)
                    .ok()
                    .filter(|&id| id <= dds::MAX_DOMAIN_ID)
                    .ok_or_else(|| {
                        bad(
                            parameters,
                            DOMAIN_ID,
                            format!("{value} is not a domain id 0..={}", dds::MAX_DOMAIN_ID),
                        )
                    })
            })
            .transpose()?;
        let dds_networks = parameters
            .string_array(DDS_NETWORKS)?
            .map(|networks| {
                dds::parse_networks(&networks.join(","), DDS_NETWORKS)
                    .map_err(|error| bad(parameters, DDS_NETWORKS, error.to_string()))
            })
            .transpose()?;
        let run_dir = parameters
            .string(RUN_DIR)?
            .map_or(default_run_dir, PathBuf::from);
        let status_rate_hz = parameters.f64(STATUS_RATE_HZ)?.unwrap_or(2.0);
        if !(status_rate_hz.is_finite() && status_rate_hz > 0.0) {
            return Err(bad(
                parameters,
                STATUS_RATE_HZ,
                format!("{status_rate_hz} is not a positive rate"),
            ));
        }
        let expert_bag = match (
            parameters
                .string(EXPERT_BAG)?
                .filter(|path| !path.is_empty()),
            parameters
                .string(EXPERT_MAPPING)?
                .filter(|path| !path.is_empty()),
        ) {
            (Some(bag), Some(mapping)) => Some((PathBuf::from(bag), PathBuf::from(mapping))),
            (None, None) => None,
            (Some(_), None) => {
                return Err(bad(
                    parameters,
                    EXPERT_BAG,
                    format!("needs {EXPERT_MAPPING} too"),
                ))
            }
            (None, Some(_)) => {
                return Err(bad(
                    parameters,
                    EXPERT_MAPPING,
                    format!("needs {EXPERT_BAG} too"),
                ))
            }
        };
        let expert_msg_path = expert_msg_path(parameters)?;
        let (sac, sac_parameters) = sac_config(parameters)?;
        Ok(Self {
            domain_id,
            dds_networks,
            run_dir,
            status_rate_hz,
            expert_bag,
            expert_msg_path,
            expert_topic: parameters.bool(EXPERT_TOPIC)?.unwrap_or(false),
            expert_live_mapping: parameters
                .string(EXPERT_LIVE_MAPPING)?
                .filter(|path| !path.is_empty())
                .map(PathBuf::from),
            checkpoint_with_replay: parameters.bool(CHECKPOINT_WITH_REPLAY)?.unwrap_or(true),
            checkpoint_interval_steps: parameters.u64(CHECKPOINT_INTERVAL_STEPS)?.unwrap_or(50_000),
            evaluation: EvalSchedule {
                interval_steps: parameters.u64(EVAL_INTERVAL_STEPS)?.unwrap_or(10_000),
                episodes: match parameters.u64(EVAL_EPISODES)?.unwrap_or(10) {
                    0 => return Err(bad(
                        parameters,
                        EVAL_EPISODES,
                        "0 episodes: at least 1 (turn evaluation off with eval_interval_steps: 0)"
                            .to_owned(),
                    )),
                    episodes => u32::try_from(episodes).map_err(|_| {
                        bad(
                            parameters,
                            EVAL_EPISODES,
                            format!("{episodes} episodes is too many"),
                        )
                    })?,
                },
            },
            max_env_steps: parameters.u64(MAX_ENV_STEPS)?.unwrap_or(0),
            sac,
            sac_parameters,
        })
    }

    /// The parameters as resolved, for the run directory's `params.yaml`.
    pub fn to_parameters(&self) -> Parameters {
        let mut parameters = Parameters::default();
        let mut set = |name: &str, value| parameters.set(name, value, "resolved".to_owned());
        if let Some(domain_id) = self.domain_id {
            set(DOMAIN_ID, ParamValue::Integer(domain_id.into()));
        }
        if let Some(networks) = &self.dds_networks {
            set(
                DDS_NETWORKS,
                ParamValue::StringArray(networks.iter().map(ToString::to_string).collect()),
            );
        }
        set(
            RUN_DIR,
            ParamValue::String(self.run_dir.display().to_string()),
        );
        set(STATUS_RATE_HZ, ParamValue::Double(self.status_rate_hz));
        if let Some((bag, mapping)) = &self.expert_bag {
            set(EXPERT_BAG, ParamValue::String(bag.display().to_string()));
            set(
                EXPERT_MAPPING,
                ParamValue::String(mapping.display().to_string()),
            );
        }
        if !self.expert_msg_path.is_empty() {
            set(
                EXPERT_MSG_PATH,
                ParamValue::StringArray(
                    self.expert_msg_path
                        .iter()
                        .map(|dir| dir.display().to_string())
                        .collect(),
                ),
            );
        }
        set(EXPERT_TOPIC, ParamValue::Bool(self.expert_topic));
        if let Some(mapping) = &self.expert_live_mapping {
            set(
                EXPERT_LIVE_MAPPING,
                ParamValue::String(mapping.display().to_string()),
            );
        }
        set(
            CHECKPOINT_WITH_REPLAY,
            ParamValue::Bool(self.checkpoint_with_replay),
        );
        let integer = |value: u64| ParamValue::Integer(i64::try_from(value).unwrap_or(i64::MAX));
        set(
            CHECKPOINT_INTERVAL_STEPS,
            integer(self.checkpoint_interval_steps),
        );
        set(EVAL_INTERVAL_STEPS, integer(self.evaluation.interval_steps));
        set(EVAL_EPISODES, integer(self.evaluation.episodes.into()));
        set(MAX_ENV_STEPS, integer(self.max_env_steps));
        for (name, value) in &self.sac_parameters {
            set(name, value.clone());
        }
        parameters
    }

    pub fn dds_options(&self) -> Result<DdsOptions, DdsError> {
        DdsOptions::from_env_with(self.domain_id, self.dds_networks.clone())
    }
}

/// `expert_msg_path`: a string list or one `:`-separated string, each entry a folder.
fn expert_msg_path(parameters: &Parameters) -> Result<Vec<PathBuf>, ParamError> {
    let entries = match parameters.get(EXPERT_MSG_PATH) {
        None | Some(ParamValue::EmptyArray) => return Ok(Vec::new()),
        Some(ParamValue::String(text)) => vec![text.clone()],
        Some(ParamValue::StringArray(list)) => list.clone(),
        Some(other) => {
            return Err(bad(
                parameters,
                EXPERT_MSG_PATH,
                format!(
                    "{} where a string list of folders (or one `:`-separated string) is expected",
                    other.type_name()
                ),
            ))
        }
    };
    let folders: Vec<PathBuf> = entries
        .iter()
        .flat_map(|entry| entry.split(':'))
        .filter(|dir| !dir.is_empty())
        .map(PathBuf::from)
        .collect();
    if let Some(dir) = folders.iter().find(|dir| !dir.is_dir()) {
        return Err(bad(
            parameters,
            EXPERT_MSG_PATH,
            format!("{} is not a folder", dir.display()),
        ));
    }
    Ok(folders)
}

/// The core's config from the `sac.*` parameters, with their names for error messages.
fn sac_config(
    parameters: &Parameters,
) -> Result<(sac_eo::SacEoConfig, Vec<(String, ParamValue)>), ParamError> {
    let mut fields = serde_json::Map::new();
    let mut given = Vec::new();
    for name in parameters
        .names()
        .filter(|name| name.starts_with(SAC_PREFIX))
    {
        let value = parameters.get(name).expect("listed by names()");
        let json = value
            .to_json()
            .ok_or_else(|| bad(parameters, name, format!("{value} is not finite")))?;
        fields.insert(name[SAC_PREFIX.len()..].to_owned(), json);
        given.push((name.to_owned(), value.clone()));
    }
    let config: sac_eo::SacEoConfig = serde_json::from_value(serde_json::Value::Object(fields))
        .map_err(|error| {
            let names: Vec<String> = given
                .iter()
                .map(|(name, value)| format!("{name}={value}"))
                .collect();
            ParamError::BadValue {
                name: format!("{SAC_PREFIX}*"),
                origin: names.join(", "),
                reason: error.to_string(),
            }
        })?;
    config.validate().map_err(|error| ParamError::BadValue {
        name: format!("{SAC_PREFIX}*"),
        origin: "the SAC-EO config".to_owned(),
        reason: error.to_string(),
    })?;
    Ok((config, given))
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

/// What became of an accepted transition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Recorded {
    /// Stored for learning.
    Learned,
    /// Part of an evaluation episode: only its reward counts, toward the evaluation return.
    Evaluated { episode_ended: bool },
    /// Not stored (no agent yet, or the core rejected it).
    Dropped,
}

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

/// The SAC-EO agent behind the node, fed with accepted inputs only. It is created at the first
/// EnvSpec, when the observation and action sizes are known.
pub struct Core {
    config: SacEoConfig,
    agent: Option<SacEo>,
    /// (observation, action) sizes of the agent.
    sizes: Option<(u32, u32)>,
    waiting: BTreeMap<u32, Waiting>,
    pending_updates: u64,
    /// Expert trajectories that arrived before the agent existed, with where they came from.
    pending_experts: Vec<(String, Vec<Vec<f32>>)>,
    /// Expert states of rejected trajectories (wrong size, NaN/inf).
    dropped_expert_states: u64,
    /// Live expert states of the current episode of each expert episode number.
    live_expert: BTreeMap<u32, Vec<Vec<f32>>>,
    rate_window: (Instant, u64),
    updates_per_s: f64,
    /// An EnvSpec was accepted: until then the node waits, even with a resumed agent.
    has_spec: bool,
    evaluation: Evaluation,
    /// Every env id an episode began on.
    envs_seen: std::collections::HashSet<u32>,
    /// Algorithm 1's trajectory length E: the EnvSpec's episode length.
    trajectory_length: u64,
    /// Steps learned from since the current trajectory began (none began yet: `None`). With N
    /// envs in parallel a trajectory still spans E steps, so the models train once per E steps
    /// and not at every env's reset.
    steps_in_trajectory: Option<u64>,
}

impl Core {
    pub fn new(config: SacEoConfig, schedule: EvalSchedule) -> Self {
        Self {
            config,
            agent: None,
            sizes: None,
            waiting: BTreeMap::new(),
            pending_updates: 0,
            pending_experts: Vec::new(),
            dropped_expert_states: 0,
            live_expert: BTreeMap::new(),
            rate_window: (Instant::now(), 0),
            updates_per_s: 0.0,
            has_spec: false,
            evaluation: Evaluation::new(schedule),
            envs_seen: std::collections::HashSet::new(),
            trajectory_length: 1,
            steps_in_trajectory: None,
        }
    }

    /// Continues with an agent loaded from a checkpoint (its sizes bind the EnvSpecs), whose
    /// run last completed an evaluation round, as (learned steps, mean return), if any.
    pub fn resume(&mut self, agent: SacEo, last_evaluated: Option<(u64, f64)>) {
        self.evaluation.next_at = self
            .evaluation
            .schedule
            .after(last_evaluated.map(|(steps, _)| steps));
        if let Some((_, mean_return)) = last_evaluated {
            self.evaluation.last_mean_return = mean_return;
        }
        self.sizes = Some((agent.obs_dim() as u32, agent.act_dim() as u32));
        self.rate_window = (Instant::now(), agent.counters().updates);
        self.agent = Some(agent);
        for (source, trajectory) in std::mem::take(&mut self.pending_experts) {
            self.add_expert_trajectory(&source, trajectory);
        }
    }

    /// A restarted or additional bridge must simulate the sizes the agent was built for.
    pub fn check_spec(&self, spec: &EnvSpec) -> Result<(), String> {
        match self.sizes {
            Some(sizes) if sizes != (spec.observation_size, spec.action_size) => Err(format!(
                "EnvSpec of bridge {:?} rejected: observation/action sizes {}/{}, the agent was built for {}/{}",
                spec.bridge_id, spec.observation_size, spec.action_size, sizes.0, sizes.1
            )),
            _ => Ok(()),
        }
    }

    /// Builds the agent at the first accepted EnvSpec.
    pub fn start(&mut self, spec: &EnvSpec) -> anyhow::Result<()> {
        self.has_spec = true;
        self.trajectory_length = u64::from(spec.episode_length.max(1));
        if self.agent.is_some() {
            return Ok(());
        }
        let agent = SacEo::new(
            self.config.clone(),
            spec.observation_size as usize,
            spec.action_size as usize,
        )?;
        self.agent = Some(agent);
        self.sizes = Some((spec.observation_size, spec.action_size));
        for (source, trajectory) in std::mem::take(&mut self.pending_experts) {
            self.add_expert_trajectory(&source, trajectory);
        }
        Ok(())
    }

    pub fn phase(&self) -> &'static str {
        match &self.agent {
            _ if !self.has_spec => "waiting_for_spec",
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

    /// Adds an expert trajectory from `source` (a bag, or a live topic and expert episode) to
    /// D^e, kept until the agent exists. One of the wrong state size or with NaN/inf is rejected
    /// with a warning naming its source and the core's reason, and its states are counted.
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

    /// Counts expert samples that never became states (live input through a mapping file:
    /// undecodable, or not fitting the mapping) in `dropped_expert_states`.
    pub fn count_dropped_expert_states(&mut self, count: u64) {
        self.dropped_expert_states += count;
    }

    /// Collects live expert states; a terminal state completes its episode's trajectory.
    pub fn add_expert_state(&mut self, state: ExpertState) {
        let states = self.live_expert.entry(state.episode).or_default();
        states.push(to_f32(&state.state));
        if state.terminal {
            let trajectory = self.live_expert.remove(&state.episode).unwrap_or_default();
            let source = format!(
                "{} expert episode {}",
                dds::EXPERT_STATE.name,
                state.episode
            );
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

    /// An accepted first observation: the env waits for step 0, and either an evaluation
    /// episode begins (one of a due round) or a learning one, which starts a trajectory (Algorithm 1 lines 3-6:
    /// models, delta_max, eps_k, the expert batch) once the current one has its E steps.
    pub fn begin_episode(&mut self, observation: &Observation) {
        let Some(agent) = &mut self.agent else {
            return;
        };
        self.envs_seen.insert(observation.env_id);
        let evaluate = self
            .evaluation
            .begin_episode(agent.counters().env_steps, observation);
        if !evaluate
            && self
                .steps_in_trajectory
                .is_none_or(|steps| steps >= self.trajectory_length)
        {
            agent.start_trajectory();
            self.steps_in_trajectory = Some(0);
        }
        self.waiting.insert(
            observation.env_id,
            Waiting {
                episode: observation.episode,
                step: 0,
                observation: to_f32(&observation.observation),
                deterministic: evaluate,
            },
        );
    }

    /// Waits for the step after `transition` unless its episode ended. The next episode's
    /// Observation may have come first: it keeps its waiting state.
    fn advance(
        &mut self,
        transition: &Transition,
        next_observation: Vec<f32>,
        deterministic: bool,
    ) {
        let ended = transition.terminal || transition.truncated;
        if ended {
            if self
                .waiting
                .get(&transition.env_id)
                .is_some_and(|waiting| waiting.episode == transition.episode)
            {
                self.waiting.remove(&transition.env_id);
            }
            return;
        }
        self.waiting.insert(
            transition.env_id,
            Waiting {
                episode: transition.episode,
                step: transition.step.saturating_add(1),
                observation: next_observation,
                deterministic,
            },
        );
    }

    /// An accepted transition: stored in the agent's buffers with one update owed (or counted
    /// toward its evaluation episode's return), and the env waits for the next step.
    pub fn record(&mut self, transition: &Transition, spec: &EnvSpec) -> Recorded {
        if self.agent.is_none() {
            return Recorded::Dropped;
        }
        let next_observation = to_f32(&transition.next_observation);
        let ended = transition.terminal || transition.truncated;
        if self.evaluation.record(transition) {
            self.advance(transition, next_observation, true);
            return Recorded::Evaluated {
                episode_ended: ended,
            };
        }
        let agent = self.agent.as_mut().expect("checked above");
        let observation = to_f32(&transition.observation);
        let action = normalized_action(&transition.action, spec);
        let stored = agent.store_transition(&sac_eo::Transition {
            observation: &observation,
            action: &action,
            reward: transition.reward as f32,
            next_observation: &next_observation,
            terminal: transition.terminal,
        });
        if let Err(error) = stored {
            tracing::warn!(
                "transition of env {} episode {} step {} not stored: {error}",
                transition.env_id,
                transition.episode,
                transition.step
            );
            return Recorded::Dropped;
        }
        self.pending_updates += 1;
        if let Some(steps) = &mut self.steps_in_trajectory {
            *steps += 1;
        }
        self.advance(transition, next_observation, false);
        Recorded::Learned
    }

    /// One batched inference for every waiting env; the envs no longer wait afterwards.
    pub fn act(&mut self, spec_of: impl Fn(u32) -> Option<EnvSpec>) -> anyhow::Result<Vec<Action>> {
        let Some(agent) = &mut self.agent else {
            return Ok(Vec::new());
        };
        if self.waiting.is_empty() {
            return Ok(Vec::new());
        }
        let waiting = std::mem::take(&mut self.waiting);
        let act_dim = agent.act_dim();
        let mut actions = Vec::with_capacity(waiting.len());
        // One inference per kind: sampled actions for learning, tanh(mean) for evaluation.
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
                let Some(spec) = spec_of(**env_id) else {
                    continue;
                };
                actions.push(Action {
                    header: Header::now(),
                    env_id: **env_id,
                    episode: state.episode,
                    step: state.step,
                    action: scaled_action(row, &spec),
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

    /// The status with the agent's diagnostics filled in.
    pub fn fill(&mut self, mut status: LearnerStatus) -> LearnerStatus {
        status.dropped_expert_states = self.dropped_expert_states;
        let Some(agent) = &self.agent else {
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
        status.last_eval_return = self.evaluation.last_mean_return;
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

    /// Writes a checkpoint (when there is an agent) and says where. It is written beside `dir`
    /// first and then takes its place, so a run killed while saving keeps its last checkpoint.
    pub fn save(&mut self, dir: &Path, with_replay: bool) -> anyhow::Result<Option<PathBuf>> {
        let Some(agent) = &mut self.agent else {
            return Ok(None);
        };
        let partial = dir.with_extension("partial");
        if partial.exists() {
            std::fs::remove_dir_all(&partial)?;
        }
        agent.save(&partial, with_replay)?;
        if dir.exists() {
            std::fs::remove_dir_all(dir)?;
        }
        std::fs::rename(&partial, dir)?;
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

    /// The evaluation rounds completed since the last call, oldest first.
    pub fn take_evaluations(&mut self) -> Vec<EvalRound> {
        let completed = std::mem::take(&mut self.evaluation.completed);
        let diagnostics = self.agent.as_ref().map(SacEo::diagnostics);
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
            })
            .collect()
    }
}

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
    /// (normalized units; `sac_eo::Diagnostics`).
    pub reference_disagreement: f64,
    pub expert_disagreement: f64,
    /// The critics' agreement that weighted J_pi in the last update (`sac_eo::ActorLoss`).
    pub critic_agreement: f64,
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

    /// Whether the episode that `observation` begins is an evaluation episode.
    fn begin_episode(&mut self, learned_steps: u64, observation: &Observation) -> bool {
        // An evaluation episode that never ended (its bridge restarted) is run again.
        if self.running.remove(&observation.env_id).is_some() {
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
        self.running
            .insert(observation.env_id, (observation.episode, 0.0));
        true
    }

    /// Counts `transition` toward its evaluation episode; false when it is not part of one.
    fn record(&mut self, transition: &Transition) -> bool {
        let Some((episode, total)) = self.running.get_mut(&transition.env_id) else {
            return false;
        };
        if *episode != transition.episode {
            return false;
        }
        *total += transition.reward;
        if transition.terminal || transition.truncated {
            self.returns.push(*total);
            self.running.remove(&transition.env_id);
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

/// One point of the learning curves: what a status said at some step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    pub env_steps: f64,
    pub episode_return: f64,
    pub eval_return: f64,
    pub eps_k: f64,
}

impl From<&LearnerStatus> for CurvePoint {
    fn from(status: &LearnerStatus) -> Self {
        Self {
            env_steps: status.env_steps as f64,
            episode_return: status.last_episode_return,
            eval_return: status.last_eval_return,
            eps_k: status.eps_k,
        }
    }
}

fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|value| value.is_finite())
        .fold(None, |range, value| match range {
            None => Some((value, value)),
            Some((low, high)) => Some((value.min(low), value.max(high))),
        })
        .map(|(low, high)| {
            if high > low {
                (low, high)
            } else {
                (low - 1.0, high + 1.0)
            }
        })
}

/// Writes the learning curves (episode and evaluation returns, eps_k, over env steps) as SVG.
pub fn plot_learning_curves(points: &[CurvePoint], path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        let root = SVGBackend::new(path, (960, 640)).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, bottom) = root.split_vertically(420);
        let last_step = points.iter().map(|p| p.env_steps).fold(1.0, f64::max);
        let returns = points
            .iter()
            .flat_map(|p| [p.episode_return, p.eval_return]);
        let (low, high) = finite_range(returns).unwrap_or((0.0, 1.0));
        let mut chart = ChartBuilder::on(&top)
            .caption("return per episode", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..last_step, low..high)?;
        chart.configure_mesh().x_desc("env steps").draw()?;
        let series = |select: fn(&CurvePoint) -> f64| {
            points
                .iter()
                .map(move |p| (p.env_steps, select(p)))
                .filter(|(_, y)| y.is_finite())
                .collect::<Vec<_>>()
        };
        chart
            .draw_series(LineSeries::new(series(|p| p.episode_return), &BLUE))?
            .label("training episode")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
        chart
            .draw_series(LineSeries::new(series(|p| p.eval_return), &RED))?
            .label("evaluation (deterministic)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        chart
            .configure_series_labels()
            .background_style(WHITE)
            .border_style(BLACK)
            .draw()?;
        let mut eps = ChartBuilder::on(&bottom)
            .caption("eps_k (weight of the expert term)", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..last_step, 0.0..1.0)?;
        eps.configure_mesh().x_desc("env steps").draw()?;
        eps.draw_series(LineSeries::new(series(|p| p.eps_k), &GREEN))?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|error| format!("cannot plot {}: {error}", path.display()))
}

/// Progress as the status topic reports it: steps, episodes and their returns, rates.
#[derive(Debug)]
pub struct StatusTracker {
    phase: &'static str,
    env_steps: u64,
    episodes: u32,
    last_episode_return: f64,
    running_returns: HashMap<u32, f64>,
    rate_window_start: (Instant, u64),
    env_steps_per_s: f64,
}

impl StatusTracker {
    pub fn new(now: Instant) -> Self {
        Self {
            phase: "waiting_for_spec",
            env_steps: 0,
            episodes: 0,
            last_episode_return: f64::NAN,
            running_returns: HashMap::new(),
            rate_window_start: (now, 0),
            env_steps_per_s: 0.0,
        }
    }

    /// Counts on from the steps of a resumed run.
    pub fn env_steps(&self) -> u64 {
        self.env_steps
    }

    pub fn continue_from(&mut self, env_steps: u64) {
        self.env_steps = env_steps;
        self.rate_window_start.1 = env_steps;
    }

    pub fn set_phase(&mut self, phase: &'static str) {
        self.phase = phase;
    }

    /// Counts an accepted transition; true when it ended an episode.
    pub fn record(&mut self, transition: &Transition) -> bool {
        self.env_steps += 1;
        let running = self.running_returns.entry(transition.env_id).or_insert(0.0);
        *running += transition.reward;
        if transition.terminal || transition.truncated {
            self.last_episode_return = self
                .running_returns
                .remove(&transition.env_id)
                .unwrap_or(0.0);
            self.episodes += 1;
            return true;
        }
        false
    }

    /// A status message; the rate is measured since the previous call.
    pub fn status(&mut self, now: Instant, dropped: DropCounters) -> LearnerStatus {
        let (since, steps_then) = self.rate_window_start;
        let elapsed = now.duration_since(since).as_secs_f64();
        if elapsed > 0.0 {
            self.env_steps_per_s = (self.env_steps - steps_then) as f64 / elapsed;
            self.rate_window_start = (now, self.env_steps);
        }
        let mut status = LearnerStatus {
            header: Header::now(),
            phase: self.phase.to_owned(),
            env_steps: self.env_steps,
            episodes: self.episodes,
            last_episode_return: self.last_episode_return,
            last_eval_return: f64::NAN,
            eps_k: f64::NAN,
            delta_max: f64::NAN,
            alpha: f64::NAN,
            critic_loss: f64::NAN,
            actor_loss: f64::NAN,
            model_loss: f64::NAN,
            j_pi_action_gradient: f64::NAN,
            expert_action_gradient: f64::NAN,
            env_steps_per_s: self.env_steps_per_s,
            ..LearnerStatus::default()
        };
        dropped.fill(&mut status);
        status
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn parameters(yaml: &str) -> Parameters {
        let mut parameters = Parameters::default();
        parameters
            .merge_yaml(yaml, std::path::Path::new("p.yaml"), "/learner")
            .unwrap();
        parameters
    }

    #[test]
    fn parameters_resolve_with_defaults_and_round_trip() {
        let params =
            LearnerParams::from_parameters(&Parameters::default(), "runs/x".into()).unwrap();
        assert_eq!(params.run_dir, PathBuf::from("runs/x"));
        assert_eq!(params.status_rate_hz, 2.0);
        assert_eq!(params.domain_id, None);
        let given = parameters(
            "learner:\n  ros__parameters:\n    domain_id: 21\n    dds_networks: [127.0.0.1]\n    run_dir: /tmp/r\n    status_rate_hz: 10\n",
        );
        let params = LearnerParams::from_parameters(&given, "unused".into()).unwrap();
        assert_eq!(params.domain_id, Some(21));
        assert_eq!(params.status_rate_hz, 10.0);
        let text = params.to_parameters().to_params_file(NODE_NAME);
        let again = LearnerParams::from_parameters(&parameters(&text), "unused".into()).unwrap();
        assert_eq!(again, params);
    }

    #[test]
    fn sac_parameters_configure_the_core() {
        let given = parameters(
            "learner:\n  ros__parameters:\n    sac:\n      beta: 50\n      batch_size: 64\n      expert_weighting: fixed\n",
        );
        let params = LearnerParams::from_parameters(&given, "r".into()).unwrap();
        assert_eq!(params.sac.beta, Some(50.0));
        assert_eq!(params.sac.batch_size, 64);
        assert_eq!(params.sac.expert_weighting, sac_eo::ExpertWeighting::Fixed);
        assert_eq!(params.sac.gamma, sac_eo::SacEoConfig::default().gamma);
        let text = params.to_parameters().to_params_file(NODE_NAME);
        assert!(text.contains("sac:\n      batch_size: 64\n"), "{text}");
        let again = LearnerParams::from_parameters(&parameters(&text), "r".into()).unwrap();
        assert_eq!(again, params);
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    sac:\n      betta: 5\n"),
            "r".into(),
        )
        .unwrap_err();
        assert!(error.to_string().contains("sac.betta=5"), "{error}");
        assert!(
            error.to_string().contains("unknown field `betta`"),
            "{error}"
        );
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    expert_bag: b\n"),
            "r".into(),
        )
        .unwrap_err();
        assert!(
            error.to_string().contains("needs expert_mapping too"),
            "{error}"
        );
    }

    #[test]
    fn expert_live_mapping_is_a_path_written_back_to_params_yaml() {
        let params = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    expert_live_mapping: arm.toml\n"),
            "r".into(),
        )
        .unwrap();
        assert_eq!(params.expert_live_mapping, Some(PathBuf::from("arm.toml")));
        let text = params.to_parameters().to_params_file(NODE_NAME);
        assert!(text.contains("expert_live_mapping: arm.toml"), "{text}");
        let again = LearnerParams::from_parameters(&parameters(&text), "r".into()).unwrap();
        assert_eq!(again, params);
        let none = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    expert_live_mapping: \"\"\n"),
            "r".into(),
        )
        .unwrap();
        assert_eq!(none.expert_live_mapping, None);
    }

    #[test]
    fn expert_msg_path_finds_the_expert_bags_types() {
        // A bag of a custom type without definitions, its .msg in two share trees given as
        // one `:`-separated string (as AMENT_PREFIX_PATH is written).
        let root = std::env::temp_dir().join(format!("learner-msg-path-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let (first, second) = (root.join("ws1/share"), root.join("ws2/share"));
        std::fs::create_dir_all(first.join("acme_msgs/msg")).unwrap();
        std::fs::create_dir_all(second.join("acme_msgs/msg")).unwrap();
        std::fs::write(
            second.join("acme_msgs/msg/Joint.msg"),
            "float64 angle\nfloat64 rate\n",
        )
        .unwrap();
        let dir = root.join("bag");
        let mut writer = bags::BagWriter::create(&dir, bags::WriterOptions::default()).unwrap();
        let topic = writer
            .add_topic_raw("/joint", "acme_msgs/msg/Joint", "", "", &[])
            .unwrap();
        for i in 0..4u64 {
            let mut cdr = vec![0, 1, 0, 0];
            cdr.extend_from_slice(&(i as f64).to_le_bytes());
            cdr.extend_from_slice(&(-(i as f64)).to_le_bytes());
            writer.write_raw(topic, i * 1_000_000, &cdr).unwrap();
        }
        writer.finish().unwrap();
        let map = root.join("map.toml");
        std::fs::write(
            &map,
            "[[state]]\ntopic = \"/joint\"\nfields = [\"angle\", \"rate\"]\n",
        )
        .unwrap();
        let yaml = format!(
            "learner:\n  ros__parameters:\n    expert_bag: {}\n    expert_mapping: {}\n    \
             expert_msg_path: \"{}:{}\"\n",
            dir.display(),
            map.display(),
            first.display(),
            second.display()
        );
        let params = LearnerParams::from_parameters(&parameters(&yaml), "r".into()).unwrap();
        assert_eq!(params.expert_msg_path, [first.clone(), second.clone()]);
        let (bag, mapping) = params.expert_bag.as_ref().unwrap();
        // What the learner binary does with them.
        let states = bags::load_expert_states_with(bag, mapping, &params.expert_msg_path).unwrap();
        assert_eq!(states.dimension_names, ["/joint:angle", "/joint:rate"]);
        assert_eq!(states.trajectories[0].states[3], [3.0, -3.0]);
        // Written back into params.yaml as a list, which reads back the same.
        let text = params.to_parameters().to_params_file(NODE_NAME);
        let again = LearnerParams::from_parameters(&parameters(&text), "r".into()).unwrap();
        assert_eq!(again.expert_msg_path, params.expert_msg_path);

        let missing = root.join("nowhere");
        let error = LearnerParams::from_parameters(
            &parameters(&format!(
                "learner:\n  ros__parameters:\n    expert_msg_path: [{}, {}]\n",
                first.display(),
                missing.display()
            )),
            "r".into(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            error.contains("parameter expert_msg_path")
                && error.contains("nowhere is not a folder"),
            "{error}"
        );
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    expert_msg_path: 3\n"),
            "r".into(),
        )
        .unwrap_err()
        .to_string();
        assert!(error.contains("an integer where a string list"), "{error}");
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn bad_parameters_are_named() {
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    domain_id: 400\n"),
            "r".into(),
        )
        .unwrap_err();
        assert!(
            error.to_string().contains(
                "parameter domain_id from file p.yaml (node key learner): 400 is not a domain id"
            ),
            "{error}"
        );
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    status_rate_hz: 0\n"),
            "r".into(),
        )
        .unwrap_err();
        assert!(
            error.to_string().contains("0 is not a positive rate"),
            "{error}"
        );
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    dds_networks: [eth0]\n"),
            "r".into(),
        )
        .unwrap_err();
        assert!(error.to_string().contains("\"eth0\""), "{error}");
        let error = LearnerParams::from_parameters(
            &parameters("learner:\n  ros__parameters:\n    batch_sise: 3\n"),
            "r".into(),
        )
        .unwrap_err();
        assert!(
            error.to_string().contains("unknown parameter batch_sise"),
            "{error}"
        );
    }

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

    #[test]
    fn learning_curves_are_written_as_svg() {
        let dir = std::env::temp_dir().join(format!("sac_eo_plot_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("curves.svg");
        let points: Vec<CurvePoint> = (0..50)
            .map(|step| CurvePoint {
                env_steps: f64::from(step) * 100.0,
                episode_return: if step < 3 {
                    f64::NAN
                } else {
                    f64::from(step).sqrt()
                },
                eval_return: if step % 10 == 9 {
                    f64::from(step) / 5.0
                } else {
                    f64::NAN
                },
                eps_k: 1.0 / (1.0 + f64::from(step)),
            })
            .collect();
        plot_learning_curves(&points, &path).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..100.min(svg.len())]);
        assert!(svg.contains("return per episode") && svg.contains("eps_k"));
        assert!(svg.matches("<polyline").count() >= 3, "three curves");
        plot_learning_curves(&[], &dir.join("empty.svg")).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn core_without_evaluations() -> Core {
        Core::new(
            SacEoConfig::default(),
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
        let expert_states = |core: &Core| core.agent.as_ref().unwrap().diagnostics().expert_states;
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
        let trajectories = |core: &Core| core.agent.as_ref().unwrap().counters().trajectories;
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

    #[test]
    fn episode_returns_and_rates_are_tracked_per_env() {
        let start = Instant::now();
        let mut tracker = StatusTracker::new(start);
        let step = |env_id, reward, last| Transition {
            env_id,
            reward,
            truncated: last,
            ..Transition::default()
        };
        assert!(!tracker.record(&step(0, 1.0, false)));
        assert!(!tracker.record(&step(1, 10.0, false)));
        assert!(tracker.record(&step(0, 2.0, true)));
        let status = tracker.status(start + Duration::from_secs(2), DropCounters::default());
        assert_eq!(status.env_steps, 3);
        assert_eq!(status.episodes, 1);
        assert_eq!(status.last_episode_return, 3.0);
        assert_eq!(status.env_steps_per_s, 1.5);
        assert_eq!(status.phase, "waiting_for_spec");
        assert!(status.eps_k.is_nan());
    }
}
