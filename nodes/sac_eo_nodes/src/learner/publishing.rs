//! What the learner publishes and how: the status (topic, run directory, progress line), the
//! Action writer's match, writes dropped on a full send window.

use std::time::{Duration, Instant};

use anyhow::Result;
use ros2_client::error::WriteError;
use ros2_client::{Node, Publisher};
use sac_eo_msgs::{Action, LearnerStatus};

use super::RunDir;
use crate::dds;

/// How often the status line is logged when stderr is not a terminal.
const PROGRESS_LOG_PERIOD: Duration = Duration::from_secs(15);

/// Counts publishes dropped because a reader's send window stayed full, warning at most once a
/// second.
#[derive(Default)]
pub struct BlockedWrites {
    count: u64,
    last_warning: Option<Instant>,
}

impl BlockedWrites {
    pub fn hit(&mut self, topic: &str) {
        self.count += 1;
        let now = Instant::now();
        if self
            .last_warning
            .is_none_or(|last| now.duration_since(last) >= Duration::from_secs(1))
        {
            tracing::warn!(
                "{topic}: a subscriber stopped acknowledging, {} messages dropped so far",
                self.count
            );
            self.last_warning = Some(now);
        }
    }
}

/// How long after discovery first knows of a reader on the Action topic the writer's match is
/// asked, and how often again until it has matched.
const MATCH_ASK_PERIOD: Duration = Duration::from_millis(20);

/// Whether the Action writer has matched a reader, asked without flooding the log: ros2-client
/// logs an error for each matched-reader count asked of a writer that has never matched one
/// (some 900 lines a second from a learner waiting for its bridge). Until the first match it is
/// asked only once discovery knows of a reader on the topic, and then every
/// [`MATCH_ASK_PERIOD`]; once the writer has matched, every time.
pub struct ActionReaderMatch {
    topic: String,
    ever_matched: bool,
    next_ask: Option<Instant>,
}

impl ActionReaderMatch {
    pub fn new(topic: String) -> Self {
        ActionReaderMatch {
            topic,
            ever_matched: false,
            next_ask: None,
        }
    }

    pub fn matched(&mut self, node: &Node, actions: &Publisher<Action>, now: Instant) -> bool {
        if !self.ever_matched {
            if node.subscription_count(&self.topic) == 0 {
                self.next_ask = None;
                return false;
            }
            let due = *self.next_ask.get_or_insert(now + MATCH_ASK_PERIOD);
            if now < due {
                return false;
            }
            self.next_ask = Some(now + MATCH_ASK_PERIOD);
        }
        let matched = actions.get_subscription_count(node) > 0;
        self.ever_matched |= matched;
        matched
    }
}

pub struct Status {
    pub publisher: Publisher<LearnerStatus>,
    pub blocked: BlockedWrites,
    pub run: RunDir,
    pub progress: Option<indicatif::ProgressBar>,
    /// Without a terminal the status line goes to the log every PROGRESS_LOG_PERIOD instead.
    pub last_progress_log: Option<Instant>,
    /// Set once a run-directory write failed: reported once, then publishing goes on alone.
    pub run_failed: bool,
}

impl Status {
    pub fn publish(&mut self, status: LearnerStatus) -> Result<()> {
        if let Some(progress) = &self.progress {
            progress.set_message(progress_line(&status));
        } else if self
            .last_progress_log
            .is_none_or(|last| last.elapsed() >= PROGRESS_LOG_PERIOD)
        {
            eprintln!("learner: {}", progress_line(&status));
            self.last_progress_log = Some(Instant::now());
        }
        if !self.run_failed {
            if let Err(error) = self.run.record(&status) {
                tracing::error!(
                    "cannot record the status in {}: {error:#}",
                    self.run.path.display()
                );
                self.run_failed = true;
            }
        }
        match self.publisher.publish(status) {
            Ok(()) => Ok(()),
            Err(WriteError::WouldBlock { .. }) => {
                self.blocked.hit(dds::LEARNER_STATUS.name);
                Ok(())
            }
            Err(error) => Err(anyhow::anyhow!(
                "cannot publish on {}: {error}",
                dds::LEARNER_STATUS.name
            )),
        }
    }
}

/// A one-line summary for the progress bar.
pub fn progress_line(status: &LearnerStatus) -> String {
    format!(
        "{} | steps {} | updates {} | episodes {} | return {:.2} | eval {:.2} | eps_k {:.3} | {:.0} steps/s | {:.0} updates/s",
        status.phase,
        status.env_steps,
        status.updates,
        status.episodes,
        status.last_episode_return,
        status.last_eval_return,
        status.eps_k,
        status.env_steps_per_s,
        status.updates_per_s
    )
}

/// A spinner with the status line when stderr is a terminal; nothing in logs and pipes.
pub fn progress_bar() -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {elapsed_precise} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    bar.enable_steady_tick(Duration::from_millis(200));
    Some(bar)
}
