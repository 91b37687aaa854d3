//! Another learner on the same DDS domain: both would answer the bridge's Observations (the
//! bridge drops the second answer as stale) and train on one stream. A learner that finds
//! another one's Action writer within [`STARTUP_WINDOW`] of its start is the newcomer and
//! refuses to run; one that has run longer names the newcomer in its log, once, and goes on.

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

/// A learner that meets another one this soon after its start stops. Discovery between two
/// participants on one host completes well within it (a new participant announces itself at
/// once, and the other answers).
pub const STARTUP_WINDOW: Duration = Duration::from_secs(5);
/// How often the discovered writers are looked through.
const CHECK_PERIOD: Duration = Duration::from_millis(200);

/// What [`OtherLearners::check`] found.
#[derive(Debug, PartialEq, Eq)]
pub enum Verdict {
    /// No other participant writes Actions (or none that was not reported already).
    Alone,
    /// Another participant writes Actions and this learner has just started: it must stop.
    Refuse(String),
    /// A participant that started later writes Actions: said once, the newcomer refuses.
    Newcomer(String),
}

#[derive(Debug)]
pub struct OtherLearners {
    started: Instant,
    next_check: Instant,
    reported: BTreeSet<String>,
}

impl OtherLearners {
    pub fn new(started: Instant) -> Self {
        Self {
            started,
            next_check: started,
            reported: BTreeSet::new(),
        }
    }

    /// Whether a check is due at `now` (so the discovery database is read a few times a second
    /// only).
    pub fn due(&mut self, now: Instant) -> bool {
        if now < self.next_check {
            return false;
        }
        self.next_check = now + CHECK_PERIOD;
        true
    }

    /// Judges the participants `others` (GUID prefixes) seen writing Actions on `topic` at `now`.
    pub fn check(
        &mut self,
        others: &[String],
        topic: &str,
        domain_id: u16,
        now: Instant,
    ) -> Verdict {
        let Some(other) = others.iter().find(|other| !self.reported.contains(*other)) else {
            return Verdict::Alone;
        };
        self.reported.insert(other.clone());
        if now.duration_since(self.started) < STARTUP_WINDOW {
            Verdict::Refuse(format!(
                "another learner is running on DDS domain {domain_id}: participant {other} \
                 publishes on {topic}. Two learners would both answer the bridge and train on \
                 one stream; stop that one, or give this one another domain (ROS_DOMAIN_ID or \
                 -p domain_id:=N)"
            ))
        } else {
            Verdict::Newcomer(format!(
                "a second learner joined DDS domain {domain_id}: participant {other} publishes \
                 on {topic} (it should refuse to run; this learner goes on)"
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_newcomer_refuses_and_the_running_learner_reports_it_once() {
        let start = Instant::now();
        let others = ["aa".to_owned()];
        let mut young = OtherLearners::new(start);
        assert_eq!(young.check(&[], "/a", 3, start), Verdict::Alone);
        let Verdict::Refuse(reason) = young.check(&others, "/a", 3, start + Duration::from_secs(1))
        else {
            panic!("a learner that just started refuses");
        };
        assert!(
            reason.starts_with(
                "another learner is running on DDS domain 3: participant aa publishes on /a."
            ),
            "{reason}"
        );
        let mut old = OtherLearners::new(start);
        let later = start + STARTUP_WINDOW + Duration::from_secs(1);
        assert!(matches!(
            old.check(&others, "/a", 3, later),
            Verdict::Newcomer(_)
        ));
        assert_eq!(old.check(&others, "/a", 3, later), Verdict::Alone, "once");
        assert!(old.due(later));
        assert!(!old.due(later + Duration::from_millis(10)));
    }
}
