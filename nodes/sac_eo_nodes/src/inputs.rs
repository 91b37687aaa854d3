//! Checks on what arrives from any publisher before it reaches a buffer: sizes against the
//! EnvSpec, finiteness, env ids some bridge owns, and step order within each env's episode.
//! Every rejection names the message and counts under one of the LearnerStatus reasons.

use std::collections::{BTreeMap, HashMap};

use sac_eo_msgs::{EnvSpec, LearnerStatus, Observation, Transition};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RejectReason {
    WrongSize,
    NonFinite,
    UnknownEnv,
    OutOfOrder,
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

/// Where one env is in its episode, as far as accepted messages tell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum EnvProgress {
    /// In episode `episode`, the next transition must have step `next_step`.
    Running { episode: u32, next_step: u32 },
    /// Episode `episode` ended (terminal or truncated): the next message is a later episode's.
    Ended { episode: u32 },
}

#[derive(Debug, Default)]
pub struct InputValidator {
    /// Latest spec of each bridge, by bridge id.
    specs: BTreeMap<String, EnvSpec>,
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

    pub fn specs(&self) -> impl Iterator<Item = &EnvSpec> {
        self.specs.values()
    }

    /// The spec of the bridge that owns `env_id`.
    pub fn spec_of(&self, env_id: u32) -> Option<&EnvSpec> {
        self.specs.values().find(|spec| owns(spec, env_id))
    }

    /// Accepts a bridge's spec. A spec whose env ids overlap another bridge's replaces that
    /// bridge (a restarted bridge comes back with a new id and the same env ids); its envs'
    /// episode tracking starts over. Every bridge must simulate the same task: one of another
    /// task is a second run on this DDS domain, whose transitions must not train this policy.
    pub fn add_spec(&mut self, spec: EnvSpec) -> Result<(), String> {
        check_spec(&spec)?;
        if let Some(other) = self.specs.values().find(|other| other.task != spec.task) {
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
        if let Some(other) = self.specs.values().find(|other| {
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
            .specs
            .values()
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
        self.specs.insert(spec.bridge_id.clone(), spec);
        Ok(())
    }

    fn counted<T>(&mut self, result: Result<T, Rejected>) -> Result<T, Rejected> {
        if let Err(rejected) = &result {
            self.dropped.count(rejected.reason);
        }
        result
    }

    /// Checks the first observation of an episode; accepted, it starts that episode at step 0.
    pub fn check_observation(&mut self, observation: &Observation) -> Result<(), Rejected> {
        let result = self.observation_verdict(observation);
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

    fn observation_verdict(&self, observation: &Observation) -> Result<(), Rejected> {
        let what = format!(
            "Observation of env {} episode {}",
            observation.env_id, observation.episode
        );
        let spec = self.owner(observation.env_id, &what)?;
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
    pub fn check_transition(&mut self, transition: &Transition) -> Result<(), Rejected> {
        let closes_previous = (transition.terminal || transition.truncated)
            && self.closing.get(&transition.env_id) == Some(&(transition.episode, transition.step));
        if closes_previous {
            // Checked like any transition except for its order, which `closing` vouches for.
            let result = self.transition_content_verdict(transition).map(|_| ());
            if result.is_ok() {
                self.closing.remove(&transition.env_id);
            }
            return self.counted(result);
        }
        let result = self.transition_verdict(transition);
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

    fn transition_verdict(&self, transition: &Transition) -> Result<(), Rejected> {
        let what = self.transition_content_verdict(transition)?;
        // A learner that joins mid-episode accepts the first transition it sees of an env:
        // each transition is complete in itself.
        let in_order = match self.progress.get(&transition.env_id) {
            None => true,
            Some(EnvProgress::Running { episode, next_step }) => {
                transition.episode > *episode
                    || (transition.episode == *episode && transition.step == *next_step)
            }
            Some(EnvProgress::Ended { episode }) => transition.episode > *episode,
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
    fn transition_content_verdict(&self, transition: &Transition) -> Result<String, Rejected> {
        let what = format!(
            "Transition of env {} episode {} step {}",
            transition.env_id, transition.episode, transition.step
        );
        let spec = self.owner(transition.env_id, &what)?;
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

    fn owner(&self, env_id: u32, what: &str) -> Result<&EnvSpec, Rejected> {
        self.spec_of(env_id).ok_or_else(|| {
            let owned: Vec<String> = self
                .specs
                .values()
                .map(|spec| {
                    format!(
                        "{}..{} ({:?})",
                        spec.first_env_id,
                        u64::from(spec.first_env_id) + u64::from(spec.num_envs),
                        spec.bridge_id
                    )
                })
                .collect();
            reject(
                RejectReason::UnknownEnv,
                format!(
                    "{what}: no EnvSpec owns env {env_id} (known: {})",
                    if owned.is_empty() {
                        "none".to_owned()
                    } else {
                        owned.join(", ")
                    }
                ),
            )
        })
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
        inputs.add_spec(spec("a", 0)).unwrap();
        inputs.check_observation(&observation(1, 0)).unwrap();
        inputs.check_transition(&transition(1, 0, 0)).unwrap();
        let mut last = transition(1, 0, 1);
        last.terminal = true;
        inputs.check_transition(&last).unwrap();
        inputs.check_observation(&observation(1, 1)).unwrap();
        inputs.check_transition(&transition(1, 1, 0)).unwrap();
        assert_eq!(inputs.dropped(), DropCounters::default());
    }

    #[test]
    fn each_kind_of_bad_input_is_rejected_and_counted() {
        let mut inputs = InputValidator::default();
        let error = inputs.check_transition(&transition(0, 0, 0)).unwrap_err();
        assert_eq!(error.reason, RejectReason::UnknownEnv);
        assert!(
            error
                .message
                .contains("no EnvSpec owns env 0 (known: none)"),
            "{error}"
        );
        inputs.add_spec(spec("a", 0)).unwrap();
        let error = inputs.check_transition(&transition(5, 0, 0)).unwrap_err();
        assert!(
            error
                .message
                .contains("no EnvSpec owns env 5 (known: 0..2 (\"a\"))"),
            "{error}"
        );

        let mut short = transition(0, 0, 0);
        short.next_observation.pop();
        let error = inputs.check_transition(&short).unwrap_err();
        assert_eq!(error.reason, RejectReason::WrongSize);
        assert!(
            error
                .message
                .contains("next_observation has 1 values, the EnvSpec says 2"),
            "{error}"
        );
        let mut nan = transition(0, 0, 0);
        nan.action[0] = f64::NAN;
        let error = inputs.check_transition(&nan).unwrap_err();
        assert_eq!(error.reason, RejectReason::NonFinite);
        assert!(error.message.contains("action[0] is NaN"), "{error}");
        let mut infinite = transition(0, 0, 0);
        infinite.reward = f64::INFINITY;
        assert_eq!(
            inputs.check_transition(&infinite).unwrap_err().reason,
            RejectReason::NonFinite
        );

        inputs.check_transition(&transition(0, 0, 0)).unwrap();
        let error = inputs.check_transition(&transition(0, 0, 0)).unwrap_err();
        assert_eq!(error.reason, RejectReason::OutOfOrder, "duplicate");
        assert_eq!(
            inputs
                .check_transition(&transition(0, 0, 5))
                .unwrap_err()
                .reason,
            RejectReason::OutOfOrder
        );
        assert_eq!(
            inputs
                .check_observation(&observation(0, 0))
                .unwrap_err()
                .reason,
            RejectReason::OutOfOrder
        );
        inputs.check_transition(&transition(0, 0, 1)).unwrap();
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
    fn the_last_transition_may_arrive_after_the_next_episodes_observation() {
        let mut inputs = InputValidator::default();
        inputs.add_spec(spec("a", 0)).unwrap();
        inputs.check_observation(&observation(0, 0)).unwrap();
        inputs.check_transition(&transition(0, 0, 0)).unwrap();
        inputs.check_observation(&observation(0, 1)).unwrap();
        let mut last = transition(0, 0, 1);
        assert_eq!(
            inputs.check_transition(&last).unwrap_err().reason,
            RejectReason::OutOfOrder,
            "only an episode's end may come late"
        );
        last.truncated = true;
        inputs.check_transition(&last).unwrap();
        assert_eq!(
            inputs.check_transition(&last).unwrap_err().reason,
            RejectReason::OutOfOrder,
            "and only once"
        );
        inputs.check_transition(&transition(0, 1, 0)).unwrap();
        assert_eq!(inputs.dropped().out_of_order, 2);
    }

    #[test]
    fn specs_are_checked_and_a_restarted_bridge_restarts_its_envs() {
        let mut inputs = InputValidator::default();
        inputs.add_spec(spec("a", 0)).unwrap();
        inputs.add_spec(spec("b", 2)).unwrap();
        let mut wider = spec("c", 4);
        wider.observation_size = 3;
        let error = inputs.add_spec(wider).unwrap_err();
        assert!(error.contains("sizes 3/1, bridge \"a\" 2/1"), "{error}");
        let mut other_task = spec("e", 0);
        other_task.task = "walker-walk".into();
        let error = inputs.add_spec(other_task).unwrap_err();
        assert!(
            error.contains(
                "bridge \"e\" is for task \"walker-walk\", bridge \"a\" (env ids 0..2) for \"point_mass-easy\""
            ),
            "{error}"
        );
        let mut bad = spec("d", 8);
        bad.action_low = vec![2.0];
        assert!(inputs
            .add_spec(bad)
            .unwrap_err()
            .contains("action bound 0 is [2, 1]"));

        inputs.check_transition(&transition(2, 3, 7)).unwrap();
        assert!(inputs.check_transition(&transition(2, 0, 0)).is_err());
        // The same bridge again, or a new one on its env ids: episodes start over.
        inputs.add_spec(spec("b", 2)).unwrap();
        inputs.check_transition(&transition(2, 0, 0)).unwrap();
        inputs.add_spec(spec("b-restarted", 2)).unwrap();
        inputs.check_transition(&transition(2, 0, 0)).unwrap();
        assert_eq!(inputs.specs().count(), 2);
        // A new bridge over env ids 1..3 replaces both "a" (0..2) and "b-restarted" (2..4).
        inputs.add_spec(spec("wide", 1)).unwrap();
        assert_eq!(inputs.specs().count(), 1);
        assert_eq!(
            inputs
                .check_transition(&transition(0, 0, 0))
                .unwrap_err()
                .reason,
            RejectReason::UnknownEnv
        );
        inputs.check_transition(&transition(1, 0, 0)).unwrap();
    }
}
