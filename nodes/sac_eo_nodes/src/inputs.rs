//! Checks on what arrives from any publisher before it reaches a buffer: sizes against the
//! EnvSpec, finiteness, env ids some bridge owns, the participant that owns them, and step order
//! within each env's episode. Every rejection names the message and counts under one of the
//! LearnerStatus reasons.

use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::time::{Duration, Instant};

use ros2_client::MessageInfo;
use sac_eo_msgs::{EnvSpec, LearnerStatus, Observation, Transition};

/// The DDS participant a sample came from (its writer's GUID prefix). A bridge publishes its
/// EnvSpec, Observations and Transitions from one participant, so only that participant speaks
/// for its envs: anyone else on the domain can write well-formed samples for them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct Participant(pub [u8; 12]);

impl Participant {
    pub fn of(info: &MessageInfo) -> Self {
        let gid = info.publisher_gid().to_bytes16();
        Self(
            gid[..12]
                .try_into()
                .expect("a GUID starts with a 12-byte prefix"),
        )
    }
}

impl fmt::Display for Participant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for byte in self.0 {
            write!(f, "{byte:02x}")?;
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RejectReason {
    WrongSize,
    NonFinite,
    UnknownEnv,
    OutOfOrder,
}

impl RejectReason {
    /// As the LearnerStatus counter names it.
    pub fn name(self) -> &'static str {
        match self {
            RejectReason::WrongSize => "wrong_size",
            RejectReason::NonFinite => "non_finite",
            RejectReason::UnknownEnv => "unknown_env",
            RejectReason::OutOfOrder => "out_of_order",
        }
    }
}

/// How often at most [`RejectLog`] writes a line per reason.
pub const REJECT_LOG_INTERVAL: Duration = Duration::from_secs(10);

/// The log lines of rejected inputs, limited per reason: the first rejection of a reason at
/// once, then at most one line per [`REJECT_LOG_INTERVAL`], which says how many of that reason
/// were not logged since the previous line (a flood of 20,000 bad samples writes a few lines;
/// LearnerStatus counts every one).
#[derive(Debug)]
pub struct RejectLog {
    interval: Duration,
    /// Per reason: when its last line was written, and the rejections not logged since.
    reasons: HashMap<RejectReason, (Instant, u64)>,
}

impl Default for RejectLog {
    fn default() -> Self {
        Self::new(REJECT_LOG_INTERVAL)
    }
}

impl RejectLog {
    pub fn new(interval: Duration) -> Self {
        Self {
            interval,
            reasons: HashMap::new(),
        }
    }

    /// The line to log for `rejected` now, or `None` when its reason had one lately.
    pub fn line(&mut self, rejected: &Rejected, now: Instant) -> Option<String> {
        let reason = rejected.reason;
        match self.reasons.get_mut(&reason) {
            Some((last, unlogged)) if now.duration_since(*last) < self.interval => {
                *unlogged += 1;
                None
            }
            Some((last, 0)) => {
                *last = now;
                Some(format!("rejected: {rejected}"))
            }
            Some((last, unlogged)) => {
                let line = format!(
                    "rejected: {rejected} (and {unlogged} more {} rejections in the {:.0} s \
                     before, not logged)",
                    reason.name(),
                    now.duration_since(*last).as_secs_f64()
                );
                *last = now;
                *unlogged = 0;
                Some(line)
            }
            None => {
                self.reasons.insert(reason, (now, 0));
                Some(format!("rejected: {rejected}"))
            }
        }
    }

    /// Lines for the rejections not logged yet, per reason (at the end of a run).
    pub fn finish(&mut self) -> Vec<String> {
        let mut lines: Vec<(RejectReason, u64)> = self
            .reasons
            .iter_mut()
            .filter(|(_, (_, unlogged))| *unlogged > 0)
            .map(|(reason, (_, unlogged))| (*reason, std::mem::take(unlogged)))
            .collect();
        lines.sort_by_key(|(reason, _)| reason.name());
        lines
            .into_iter()
            .map(|(reason, unlogged)| {
                format!(
                    "rejected: {unlogged} more {} rejections, not logged",
                    reason.name()
                )
            })
            .collect()
    }
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct Rejected {
    pub reason: RejectReason,
    pub message: String,
}

/// Rejected inputs by reason, as LearnerStatus reports them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DropCounters {
    pub wrong_size: u64,
    pub non_finite: u64,
    pub unknown_env: u64,
    pub out_of_order: u64,
}

impl DropCounters {
    fn count(&mut self, reason: RejectReason) {
        let counter = match reason {
            RejectReason::WrongSize => &mut self.wrong_size,
            RejectReason::NonFinite => &mut self.non_finite,
            RejectReason::UnknownEnv => &mut self.unknown_env,
            RejectReason::OutOfOrder => &mut self.out_of_order,
        };
        *counter += 1;
    }

    pub fn fill(&self, status: &mut LearnerStatus) {
        status.dropped_wrong_size = self.wrong_size;
        status.dropped_non_finite = self.non_finite;
        status.dropped_unknown_env = self.unknown_env;
        status.dropped_out_of_order = self.out_of_order;
    }
}

/// Where one env is in its episode, as far as accepted messages tell. Only an Observation (the
/// bridge's reset) starts an episode of an env already seen; a Transition must follow its env's
/// last accepted step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum EnvProgress {
    /// In episode `episode`, the next transition must have step `next_step`.
    Running { episode: u32, next_step: u32 },
    /// Episode `episode` ended (terminal or truncated): the next message is a later episode's.
    Ended { episode: u32 },
}

#[derive(Debug, Default)]
pub struct InputValidator {
    /// Latest spec of each bridge, by bridge id, with the participant that published it.
    specs: BTreeMap<String, (EnvSpec, Participant)>,
    progress: HashMap<u32, EnvProgress>,
    /// Per env, (episode, step) of the last transition of the previous episode when the next
    /// episode's Observation came first: topics are not ordered among each other, so the bridge's
    /// final Transition may arrive after the Observation it published next.
    closing: HashMap<u32, (u32, u32)>,
    dropped: DropCounters,
}

fn reject(reason: RejectReason, message: String) -> Rejected {
    Rejected { reason, message }
}

impl InputValidator {
    pub fn dropped(&self) -> DropCounters {
        self.dropped
    }

    /// Counts on from a resumed run's counters.
    pub fn continue_counting(&mut self, dropped: DropCounters) {
        self.dropped = dropped;
    }

    pub fn specs(&self) -> impl Iterator<Item = &EnvSpec> {
        self.specs.values().map(|(spec, _)| spec)
    }

    /// The spec of the bridge that owns `env_id`.
    pub fn spec_of(&self, env_id: u32) -> Option<&EnvSpec> {
        self.specs().find(|spec| owns(spec, env_id))
    }

    /// Accepts a bridge's spec. A spec whose env ids overlap another bridge's replaces that
    /// bridge (a restarted bridge comes back with a new id and the same env ids); its envs'
    /// episode tracking starts over. Every bridge must simulate the same task: one of another
    /// task is a second run on this DDS domain, whose transitions must not train this policy.
    pub fn add_spec(&mut self, spec: EnvSpec, from: Participant) -> Result<(), String> {
        check_spec(&spec)?;
        if let Some(other) = self.specs().find(|other| other.task != spec.task) {
            return Err(format!(
                "EnvSpec of bridge {:?} is for task {:?}, bridge {:?} (env ids {}..{}) for {:?}: \
                 another run on this DDS domain?",
                spec.bridge_id,
                spec.task,
                other.bridge_id,
                other.first_env_id,
                u64::from(other.first_env_id) + u64::from(other.num_envs),
                other.task
            ));
        }
        let replaced =
            |other: &EnvSpec| other.bridge_id == spec.bridge_id || ranges_overlap(other, &spec);
        if let Some(other) = self.specs().find(|other| {
            !replaced(other)
                && (other.observation_size, other.action_size)
                    != (spec.observation_size, spec.action_size)
        }) {
            return Err(format!(
                "EnvSpec of bridge {:?} has observation/action sizes {}/{}, bridge {:?} {}/{}",
                spec.bridge_id,
                spec.observation_size,
                spec.action_size,
                other.bridge_id,
                other.observation_size,
                other.action_size
            ));
        }
        let gone: Vec<EnvSpec> = self
            .specs()
            .filter(|other| replaced(other))
            .cloned()
            .collect();
        for old in &gone {
            if old.bridge_id != spec.bridge_id {
                tracing::warn!(
                    "bridge {:?} (env ids {}..{}) replaces bridge {:?}",
                    spec.bridge_id,
                    spec.first_env_id,
                    u64::from(spec.first_env_id) + u64::from(spec.num_envs),
                    old.bridge_id
                );
            }
            self.specs.remove(&old.bridge_id);
        }
        let forget =
            |env_id: &u32| owns(&spec, *env_id) || gone.iter().any(|old| owns(old, *env_id));
        self.progress.retain(|env_id, _| !forget(env_id));
        self.closing.retain(|env_id, _| !forget(env_id));
        self.specs.insert(spec.bridge_id.clone(), (spec, from));
        Ok(())
    }

    fn counted<T>(&mut self, result: Result<T, Rejected>) -> Result<T, Rejected> {
        if let Err(rejected) = &result {
            self.dropped.count(rejected.reason);
        }
        result
    }

    /// Checks the first observation of an episode; accepted, it starts that episode at step 0.
    pub fn check_observation(
        &mut self,
        observation: &Observation,
        from: Participant,
    ) -> Result<(), Rejected> {
        let result = self.observation_verdict(observation, from);
        if result.is_ok() {
            if let Some(EnvProgress::Running { episode, next_step }) =
                self.progress.get(&observation.env_id)
            {
                self.closing
                    .insert(observation.env_id, (*episode, *next_step));
            }
            self.progress.insert(
                observation.env_id,
                EnvProgress::Running {
                    episode: observation.episode,
                    next_step: 0,
                },
            );
        }
        self.counted(result)
    }

    fn observation_verdict(
        &self,
        observation: &Observation,
        from: Participant,
    ) -> Result<(), Rejected> {
        let what = format!(
            "Observation of env {} episode {}",
            observation.env_id, observation.episode
        );
        let spec = self.owner(observation.env_id, from, &what)?;
        check_vector(
            &what,
            "observation",
            &observation.observation,
            spec.observation_size,
        )?;
        let stale = match self.progress.get(&observation.env_id) {
            Some(EnvProgress::Running { episode, .. }) | Some(EnvProgress::Ended { episode }) => {
                observation.episode <= *episode
            }
            None => false,
        };
        if stale {
            return Err(reject(
                RejectReason::OutOfOrder,
                format!(
                    "{what}: that episode already began ({:?})",
                    self.progress[&observation.env_id]
                ),
            ));
        }
        Ok(())
    }

    /// Checks one transition; accepted, it advances its env's episode.
    pub fn check_transition(
        &mut self,
        transition: &Transition,
        from: Participant,
    ) -> Result<(), Rejected> {
        let closes_previous = (transition.terminal || transition.truncated)
            && self.closing.get(&transition.env_id) == Some(&(transition.episode, transition.step));
        if closes_previous {
            // Checked like any transition except for its order, which `closing` vouches for.
            let result = self
                .transition_content_verdict(transition, from)
                .map(|_| ());
            if result.is_ok() {
                self.closing.remove(&transition.env_id);
            }
            return self.counted(result);
        }
        let result = self.transition_verdict(transition, from);
        if result.is_ok() {
            let progress = if transition.terminal || transition.truncated {
                EnvProgress::Ended {
                    episode: transition.episode,
                }
            } else {
                EnvProgress::Running {
                    episode: transition.episode,
                    next_step: transition.step.saturating_add(1),
                }
            };
            self.progress.insert(transition.env_id, progress);
        }
        self.counted(result)
    }

    fn transition_verdict(
        &self,
        transition: &Transition,
        from: Participant,
    ) -> Result<(), Rejected> {
        let what = self.transition_content_verdict(transition, from)?;
        // A learner that joins mid-episode accepts the first transition it sees of an env:
        // each transition is complete in itself. Later ones follow their env's last accepted
        // step; a later episode begins only with its Observation, so a transition that claims
        // one (a lost reset, or a forged episode number) is dropped: adopted, it would make
        // every real sample after it look stale.
        let in_order = match self.progress.get(&transition.env_id) {
            None => true,
            Some(EnvProgress::Running { episode, next_step }) => {
                transition.episode == *episode && transition.step == *next_step
            }
            Some(EnvProgress::Ended { .. }) => false,
        };
        if !in_order {
            return Err(reject(
                RejectReason::OutOfOrder,
                format!(
                    "{what}: duplicate or out of order (expected {:?})",
                    self.progress[&transition.env_id]
                ),
            ));
        }
        Ok(())
    }

    /// Sizes, finiteness and owner; returns how to name the transition in messages.
    fn transition_content_verdict(
        &self,
        transition: &Transition,
        from: Participant,
    ) -> Result<String, Rejected> {
        let what = format!(
            "Transition of env {} episode {} step {}",
            transition.env_id, transition.episode, transition.step
        );
        let spec = self.owner(transition.env_id, from, &what)?;
        check_vector(
            &what,
            "observation",
            &transition.observation,
            spec.observation_size,
        )?;
        check_vector(&what, "action", &transition.action, spec.action_size)?;
        check_vector(
            &what,
            "next_observation",
            &transition.next_observation,
            spec.observation_size,
        )?;
        if !transition.reward.is_finite() {
            return Err(reject(
                RejectReason::NonFinite,
                format!("{what}: reward is {}", transition.reward),
            ));
        }
        Ok(what)
    }

    /// The spec of the bridge that owns `env_id`, if `from` is that bridge's participant.
    fn owner(&self, env_id: u32, from: Participant, what: &str) -> Result<&EnvSpec, Rejected> {
        if let Some((spec, owner)) = self.specs.values().find(|(spec, _)| owns(spec, env_id)) {
            if *owner != from {
                return Err(reject(
                    RejectReason::UnknownEnv,
                    format!(
                        "{what}: env {env_id} belongs to bridge {:?} (participant {owner}), \
                         this sample came from participant {from}",
                        spec.bridge_id
                    ),
                ));
            }
            return Ok(spec);
        }
        {
            let owned: Vec<String> = self
                .specs()
                .map(|spec| {
                    format!(
                        "{}..{} ({:?})",
                        spec.first_env_id,
                        u64::from(spec.first_env_id) + u64::from(spec.num_envs),
                        spec.bridge_id
                    )
                })
                .collect();
            Err(reject(
                RejectReason::UnknownEnv,
                format!(
                    "{what}: no EnvSpec owns env {env_id} (known: {})",
                    if owned.is_empty() {
                        "none".to_owned()
                    } else {
                        owned.join(", ")
                    }
                ),
            ))
        }
    }
}

fn owns(spec: &EnvSpec, env_id: u32) -> bool {
    env_id >= spec.first_env_id
        && u64::from(env_id) < u64::from(spec.first_env_id) + u64::from(spec.num_envs)
}

fn ranges_overlap(a: &EnvSpec, b: &EnvSpec) -> bool {
    let end = |spec: &EnvSpec| u64::from(spec.first_env_id) + u64::from(spec.num_envs);
    u64::from(a.first_env_id) < end(b) && u64::from(b.first_env_id) < end(a)
}

fn check_vector(what: &str, field: &str, values: &[f64], size: u32) -> Result<(), Rejected> {
    if values.len() != size as usize {
        return Err(reject(
            RejectReason::WrongSize,
            format!(
                "{what}: {field} has {} values, the EnvSpec says {size}",
                values.len()
            ),
        ));
    }
    if let Some((index, value)) = values
        .iter()
        .enumerate()
        .find(|(_, value)| !value.is_finite())
    {
        return Err(reject(
            RejectReason::NonFinite,
            format!("{what}: {field}[{index}] is {value}"),
        ));
    }
    Ok(())
}

fn check_spec(spec: &EnvSpec) -> Result<(), String> {
    spec_problem(spec).map_or(Ok(()), |problem| {
        Err(format!(
            "EnvSpec of bridge {:?} rejected: {problem}",
            spec.bridge_id
        ))
    })
}

fn spec_problem(spec: &EnvSpec) -> Option<String> {
    if spec.num_envs == 0 {
        return Some("num_envs is 0".to_owned());
    }
    if spec.observation_size == 0 || spec.action_size == 0 {
        return Some(format!(
            "observation_size {} / action_size {} must be positive",
            spec.observation_size, spec.action_size
        ));
    }
    let size = spec.action_size as usize;
    if spec.action_low.len() != size || spec.action_high.len() != size {
        return Some(format!(
            "action_size {} but {} action_low and {} action_high values",
            spec.action_size,
            spec.action_low.len(),
            spec.action_high.len()
        ));
    }
    spec.action_low
        .iter()
        .zip(&spec.action_high)
        .position(|(low, high)| !(low.is_finite() && high.is_finite() && low <= high))
        .map(|index| {
            format!(
                "action bound {index} is [{}, {}]",
                spec.action_low[index], spec.action_high[index]
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    const BRIDGE: Participant = Participant([1; 12]);

    fn spec(bridge_id: &str, first_env_id: u32) -> EnvSpec {
        EnvSpec {
            bridge_id: bridge_id.into(),
            task: "point_mass-easy".into(),
            first_env_id,
            num_envs: 2,
            observation_size: 2,
            action_size: 1,
            action_low: vec![-1.0],
            action_high: vec![1.0],
            episode_length: 100,
            ..EnvSpec::default()
        }
    }

    fn transition(env_id: u32, episode: u32, step: u32) -> Transition {
        Transition {
            env_id,
            episode,
            step,
            observation: vec![0.0, 1.0],
            action: vec![0.5],
            reward: 1.0,
            next_observation: vec![0.1, 1.1],
            ..Transition::default()
        }
    }

    fn observation(env_id: u32, episode: u32) -> Observation {
        Observation {
            env_id,
            episode,
            observation: vec![0.0, 1.0],
            ..Observation::default()
        }
    }

    #[test]
    fn a_clean_episode_passes() {
        let mut inputs = InputValidator::default();
        inputs.add_spec(spec("a", 0), BRIDGE).unwrap();
        inputs
            .check_observation(&observation(1, 0), BRIDGE)
            .unwrap();
        inputs
            .check_transition(&transition(1, 0, 0), BRIDGE)
            .unwrap();
        let mut last = transition(1, 0, 1);
        last.terminal = true;
        inputs.check_transition(&last, BRIDGE).unwrap();
        inputs
            .check_observation(&observation(1, 1), BRIDGE)
            .unwrap();
        inputs
            .check_transition(&transition(1, 1, 0), BRIDGE)
            .unwrap();
        assert_eq!(inputs.dropped(), DropCounters::default());
    }

    #[test]
    fn each_kind_of_bad_input_is_rejected_and_counted() {
        let mut inputs = InputValidator::default();
        let error = inputs
            .check_transition(&transition(0, 0, 0), BRIDGE)
            .unwrap_err();
        assert_eq!(error.reason, RejectReason::UnknownEnv);
        assert!(
            error
                .message
                .contains("no EnvSpec owns env 0 (known: none)"),
            "{error}"
        );
        inputs.add_spec(spec("a", 0), BRIDGE).unwrap();
        let error = inputs
            .check_transition(&transition(5, 0, 0), BRIDGE)
            .unwrap_err();
        assert!(
            error
                .message
                .contains("no EnvSpec owns env 5 (known: 0..2 (\"a\"))"),
            "{error}"
        );

        let mut short = transition(0, 0, 0);
        short.next_observation.pop();
        let error = inputs.check_transition(&short, BRIDGE).unwrap_err();
        assert_eq!(error.reason, RejectReason::WrongSize);
        assert!(
            error
                .message
                .contains("next_observation has 1 values, the EnvSpec says 2"),
            "{error}"
        );
        let mut nan = transition(0, 0, 0);
        nan.action[0] = f64::NAN;
        let error = inputs.check_transition(&nan, BRIDGE).unwrap_err();
        assert_eq!(error.reason, RejectReason::NonFinite);
        assert!(error.message.contains("action[0] is NaN"), "{error}");
        let mut infinite = transition(0, 0, 0);
        infinite.reward = f64::INFINITY;
        assert_eq!(
            inputs
                .check_transition(&infinite, BRIDGE)
                .unwrap_err()
                .reason,
            RejectReason::NonFinite
        );

        inputs
            .check_transition(&transition(0, 0, 0), BRIDGE)
            .unwrap();
        let error = inputs
            .check_transition(&transition(0, 0, 0), BRIDGE)
            .unwrap_err();
        assert_eq!(error.reason, RejectReason::OutOfOrder, "duplicate");
        assert_eq!(
            inputs
                .check_transition(&transition(0, 0, 5), BRIDGE)
                .unwrap_err()
                .reason,
            RejectReason::OutOfOrder
        );
        assert_eq!(
            inputs
                .check_observation(&observation(0, 0), BRIDGE)
                .unwrap_err()
                .reason,
            RejectReason::OutOfOrder
        );
        inputs
            .check_transition(&transition(0, 0, 1), BRIDGE)
            .unwrap();
        assert_eq!(
            inputs.dropped(),
            DropCounters {
                wrong_size: 1,
                non_finite: 2,
                unknown_env: 2,
                out_of_order: 3
            }
        );
        let mut status = LearnerStatus::default();
        inputs.dropped().fill(&mut status);
        assert_eq!(status.dropped_out_of_order, 3);
    }

    #[test]
    fn rejections_are_logged_once_per_reason_and_interval_with_counts() {
        let start = Instant::now();
        let second = Duration::from_secs(1);
        let mut log = RejectLog::new(10 * second);
        let rejected = |reason, message: &str| Rejected {
            reason,
            message: message.to_owned(),
        };
        let size = |n: u32| rejected(RejectReason::WrongSize, &format!("size {n}"));
        assert_eq!(
            log.line(&size(0), start).as_deref(),
            Some("rejected: size 0")
        );
        for n in 1..=20_000 {
            assert_eq!(log.line(&size(n), start + second), None);
        }
        // Another reason has its own allowance.
        let stale = rejected(RejectReason::OutOfOrder, "stale");
        assert_eq!(
            log.line(&stale, start + second).as_deref(),
            Some("rejected: stale")
        );
        assert_eq!(
            log.line(&size(20_001), start + 12 * second).as_deref(),
            Some(
                "rejected: size 20001 (and 20000 more wrong_size rejections in the 12 s before, \
                 not logged)"
            )
        );
        assert_eq!(log.line(&size(20_002), start + 13 * second), None);
        assert_eq!(log.line(&stale, start + 5 * second), None);
        assert_eq!(
            log.finish(),
            [
                "rejected: 1 more out_of_order rejections, not logged",
                "rejected: 1 more wrong_size rejections, not logged"
            ]
        );
        assert!(log.finish().is_empty());
    }

    #[test]
    fn a_transition_that_claims_a_new_episode_is_dropped_not_adopted() {
        let mut inputs = InputValidator::default();
        inputs.add_spec(spec("a", 0), BRIDGE).unwrap();
        inputs
            .check_observation(&observation(0, 5), BRIDGE)
            .unwrap();
        inputs
            .check_transition(&transition(0, 5, 0), BRIDGE)
            .unwrap();
        // Well-formed, from the owner's participant even, but no reset began episode 100005.
        let forged = transition(0, 100_005, 0);
        let error = inputs.check_transition(&forged, BRIDGE).unwrap_err();
        assert_eq!(error.reason, RejectReason::OutOfOrder);
        assert!(
            error.message.contains(
                "Transition of env 0 episode 100005 step 0: duplicate or out of order \
                 (expected Running { episode: 5, next_step: 1 })"
            ),
            "{error}"
        );
        // The real stream goes on, into the next episode through its Observation.
        let mut last = transition(0, 5, 1);
        last.terminal = true;
        inputs.check_transition(&last, BRIDGE).unwrap();
        let error = inputs
            .check_transition(&transition(0, 6, 0), BRIDGE)
            .unwrap_err();
        assert!(
            error.message.contains("expected Ended { episode: 5 }"),
            "{error}"
        );
        inputs
            .check_observation(&observation(0, 6), BRIDGE)
            .unwrap();
        inputs
            .check_transition(&transition(0, 6, 0), BRIDGE)
            .unwrap();
        assert_eq!(inputs.dropped().out_of_order, 2);
    }

    #[test]
    fn only_the_participant_of_an_envs_bridge_speaks_for_it() {
        let stranger = Participant([2; 12]);
        let mut inputs = InputValidator::default();
        inputs.add_spec(spec("a", 0), BRIDGE).unwrap();
        let error = inputs
            .check_observation(&observation(0, 100_000), stranger)
            .unwrap_err();
        assert_eq!(error.reason, RejectReason::UnknownEnv);
        assert!(
            error.message.contains(
                "env 0 belongs to bridge \"a\" (participant 010101010101010101010101), \
                 this sample came from participant 020202020202020202020202"
            ),
            "{error}"
        );
        assert_eq!(
            inputs
                .check_transition(&transition(1, 0, 0), stranger)
                .unwrap_err()
                .reason,
            RejectReason::UnknownEnv
        );
        // Neither moved the envs on: the bridge's own samples are taken.
        inputs
            .check_observation(&observation(0, 0), BRIDGE)
            .unwrap();
        inputs
            .check_transition(&transition(0, 0, 0), BRIDGE)
            .unwrap();
        inputs
            .check_transition(&transition(1, 0, 0), BRIDGE)
            .unwrap();
        assert_eq!(inputs.dropped().unknown_env, 2);
    }

    #[test]
    fn the_last_transition_may_arrive_after_the_next_episodes_observation() {
        let mut inputs = InputValidator::default();
        inputs.add_spec(spec("a", 0), BRIDGE).unwrap();
        inputs
            .check_observation(&observation(0, 0), BRIDGE)
            .unwrap();
        inputs
            .check_transition(&transition(0, 0, 0), BRIDGE)
            .unwrap();
        inputs
            .check_observation(&observation(0, 1), BRIDGE)
            .unwrap();
        let mut last = transition(0, 0, 1);
        assert_eq!(
            inputs.check_transition(&last, BRIDGE).unwrap_err().reason,
            RejectReason::OutOfOrder,
            "only an episode's end may come late"
        );
        last.truncated = true;
        inputs.check_transition(&last, BRIDGE).unwrap();
        assert_eq!(
            inputs.check_transition(&last, BRIDGE).unwrap_err().reason,
            RejectReason::OutOfOrder,
            "and only once"
        );
        inputs
            .check_transition(&transition(0, 1, 0), BRIDGE)
            .unwrap();
        assert_eq!(inputs.dropped().out_of_order, 2);
    }

    #[test]
    fn specs_are_checked_and_a_restarted_bridge_restarts_its_envs() {
        let mut inputs = InputValidator::default();
        inputs.add_spec(spec("a", 0), BRIDGE).unwrap();
        inputs.add_spec(spec("b", 2), BRIDGE).unwrap();
        let mut wider = spec("c", 4);
        wider.observation_size = 3;
        let error = inputs.add_spec(wider, BRIDGE).unwrap_err();
        assert!(error.contains("sizes 3/1, bridge \"a\" 2/1"), "{error}");
        let mut other_task = spec("e", 0);
        other_task.task = "walker-walk".into();
        let error = inputs.add_spec(other_task, BRIDGE).unwrap_err();
        assert!(
            error.contains(
                "bridge \"e\" is for task \"walker-walk\", bridge \"a\" (env ids 0..2) for \"point_mass-easy\""
            ),
            "{error}"
        );
        let mut bad = spec("d", 8);
        bad.action_low = vec![2.0];
        assert!(inputs
            .add_spec(bad, BRIDGE)
            .unwrap_err()
            .contains("action bound 0 is [2, 1]"));

        inputs
            .check_transition(&transition(2, 3, 7), BRIDGE)
            .unwrap();
        assert!(inputs
            .check_transition(&transition(2, 0, 0), BRIDGE)
            .is_err());
        // The same bridge again, or a new one on its env ids: episodes start over.
        inputs.add_spec(spec("b", 2), BRIDGE).unwrap();
        inputs
            .check_transition(&transition(2, 0, 0), BRIDGE)
            .unwrap();
        inputs.add_spec(spec("b-restarted", 2), BRIDGE).unwrap();
        inputs
            .check_transition(&transition(2, 0, 0), BRIDGE)
            .unwrap();
        assert_eq!(inputs.specs().count(), 2);
        // A new bridge over env ids 1..3 replaces both "a" (0..2) and "b-restarted" (2..4).
        inputs.add_spec(spec("wide", 1), BRIDGE).unwrap();
        assert_eq!(inputs.specs().count(), 1);
        assert_eq!(
            inputs
                .check_transition(&transition(0, 0, 0), BRIDGE)
                .unwrap_err()
                .reason,
            RejectReason::UnknownEnv
        );
        inputs
            .check_transition(&transition(1, 0, 0), BRIDGE)
            .unwrap();
    }
}
