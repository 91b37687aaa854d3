//! Inputs that arrive before their env's EnvSpec: held for a grace period, then checked.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Inputs of envs that no EnvSpec owns wait this long for their bridge's spec before they are
/// checked (and rejected): topics are not ordered among each other, so a bridge's first
/// Observations can overtake its latched EnvSpec.
const SPEC_GRACE: Duration = Duration::from_secs(2);
/// At most this many inputs wait; more are checked at once.
const SPEC_GRACE_CAPACITY: usize = 4096;

/// Inputs held back while their env has no EnvSpec yet, in arrival order.
pub struct AwaitingSpec<T> {
    held: VecDeque<(Instant, T)>,
}

impl<T> Default for AwaitingSpec<T> {
    fn default() -> Self {
        Self {
            held: VecDeque::new(),
        }
    }
}

impl<T> AwaitingSpec<T> {
    /// Holds `input` when its env is not owned yet and there is room; otherwise hands it back.
    pub fn hold(&mut self, owned: bool, input: T, now: Instant) -> Option<T> {
        if owned || self.held.len() >= SPEC_GRACE_CAPACITY {
            return Some(input);
        }
        self.held.push_back((now, input));
        None
    }

    /// The held inputs whose env is owned now or whose grace ended, oldest first.
    pub fn release(&mut self, owned: impl Fn(&T) -> bool, now: Instant) -> Vec<T> {
        if self.held.is_empty() {
            return Vec::new();
        }
        let (ready, waiting): (VecDeque<_>, VecDeque<_>) = std::mem::take(&mut self.held)
            .into_iter()
            .partition(|(since, input)| owned(input) || now.duration_since(*since) >= SPEC_GRACE);
        self.held = waiting;
        ready.into_iter().map(|(_, input)| input).collect()
    }
}
