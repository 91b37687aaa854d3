//! Progress as the status topic reports it, kept from the transitions learned from.

use std::collections::HashMap;
use std::time::Instant;

use sac_eo_msgs::{Header, LearnerStatus, Transition};

use crate::inputs::DropCounters;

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

    pub fn env_steps(&self) -> u64 {
        self.env_steps
    }

    /// Counts on from a resumed run's steps and episodes.
    pub fn continue_from(&mut self, env_steps: u64, episodes: u32) {
        self.env_steps = env_steps;
        self.episodes = episodes;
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
