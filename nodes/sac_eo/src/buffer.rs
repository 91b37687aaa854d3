//! Replay buffer D and model buffer D^m: fixed-capacity rings of transitions, uniform sampling.

use crate::Error;
use nn_engine::rng::Rng;

/// One environment step, as the caller hands it in.
#[derive(Clone, Copy, Debug)]
pub struct Transition<'a> {
    pub observation: &'a [f32],
    pub action: &'a [f32],
    pub reward: f32,
    pub next_observation: &'a [f32],
    /// The episode ended in a terminal state (no bootstrapping). A time-limit truncation is not
    /// terminal.
    pub terminal: bool,
}

impl Transition<'_> {
    /// Rejects a transition with a wrong length or a NaN/inf value, naming the field.
    pub fn validate(&self, obs_dim: usize, act_dim: usize) -> Result<(), Error> {
        for (field, values, expected) in [
            ("observation", self.observation, obs_dim),
            ("action", self.action, act_dim),
            ("next_observation", self.next_observation, obs_dim),
        ] {
            if values.len() != expected {
                return Err(Error::WrongLength {
                    what: "transition",
                    field,
                    expected,
                    got: values.len(),
                });
            }
            if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(Error::NonFinite {
                    what: "transition",
                    field,
                    index,
                    value,
                });
            }
        }
        if !self.reward.is_finite() {
            return Err(Error::NonFinite {
                what: "transition",
                field: "reward",
                index: 0,
                value: self.reward,
            });
        }
        Ok(())
    }
}

/// A ring of transitions in flat row-major arrays. Storage is allocated at construction (the
/// zeroed pages of a large capacity cost nothing until written).
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayBuffer {
    pub obs_dim: usize,
    pub act_dim: usize,
    pub capacity: usize,
    /// Number of transitions held (at most `capacity`).
    pub len: usize,
    /// Where the next transition goes.
    pub next: usize,
    pub observations: Vec<f32>,
    pub actions: Vec<f32>,
    pub rewards: Vec<f32>,
    pub next_observations: Vec<f32>,
    /// 1.0 where the transition is terminal.
    pub terminals: Vec<f32>,
}

impl ReplayBuffer {
    pub fn new(obs_dim: usize, act_dim: usize, capacity: usize) -> Self {
        let buffer = ReplayBuffer {
            obs_dim,
            act_dim,
            capacity,
            len: 0,
            next: 0,
            observations: vec![0.0; capacity * obs_dim],
            actions: vec![0.0; capacity * act_dim],
            rewards: vec![0.0; capacity],
            next_observations: vec![0.0; capacity * obs_dim],
            terminals: vec![0.0; capacity],
        };
        // A mini-batch is rows scattered over all of it.
        for field in [
            &buffer.observations,
            &buffer.actions,
            &buffer.rewards,
            &buffer.next_observations,
            &buffer.terminals,
        ] {
            nn_engine::memory::advise_huge_pages(field);
        }
        buffer
    }

    /// Stores an already validated transition, overwriting the oldest when full.
    pub fn push(&mut self, t: &Transition<'_>) {
        let (i, o, a) = (self.next, self.obs_dim, self.act_dim);
        self.observations[i * o..(i + 1) * o].copy_from_slice(t.observation);
        self.actions[i * a..(i + 1) * a].copy_from_slice(t.action);
        self.rewards[i] = t.reward;
        self.next_observations[i * o..(i + 1) * o].copy_from_slice(t.next_observation);
        self.terminals[i] = if t.terminal { 1.0 } else { 0.0 };
        self.next = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Copies transition `index` into row `row` of the batch arrays.
    pub fn copy_into(&self, index: usize, row: usize, batch: &mut Batch) {
        let (o, a) = (self.obs_dim, self.act_dim);
        batch.observations[row * o..(row + 1) * o]
            .copy_from_slice(&self.observations[index * o..(index + 1) * o]);
        batch.actions[row * a..(row + 1) * a]
            .copy_from_slice(&self.actions[index * a..(index + 1) * a]);
        batch.rewards[row] = self.rewards[index];
        batch.next_observations[row * o..(row + 1) * o]
            .copy_from_slice(&self.next_observations[index * o..(index + 1) * o]);
        batch.terminals[row] = self.terminals[index];
    }

    /// Fills `batch` with `batch.rows` transitions drawn uniformly with replacement.
    pub fn sample(&self, rng: &mut Rng, batch: &mut Batch) {
        assert!(self.len > 0, "sampling an empty buffer");
        for row in 0..batch.rows {
            let index = rng.below(self.len);
            self.copy_into(index, row, batch);
        }
    }
}

/// A mini-batch of transitions, preallocated for a fixed row count.
#[derive(Clone, Debug)]
pub struct Batch {
    pub rows: usize,
    pub observations: Vec<f32>,
    pub actions: Vec<f32>,
    pub rewards: Vec<f32>,
    pub next_observations: Vec<f32>,
    pub terminals: Vec<f32>,
}

impl Batch {
    pub fn new(obs_dim: usize, act_dim: usize, rows: usize) -> Self {
        Batch {
            rows,
            observations: vec![0.0; rows * obs_dim],
            actions: vec![0.0; rows * act_dim],
            rewards: vec![0.0; rows],
            next_observations: vec![0.0; rows * obs_dim],
            terminals: vec![0.0; rows],
        }
    }
}

/// Running mean and variance (Welford, f64) of a vector stream, for the models' input and
/// target normalization.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunningStats {
    pub count: u64,
    pub mean: Vec<f64>,
    pub m2: Vec<f64>,
}

impl RunningStats {
    pub fn new(dim: usize) -> Self {
        RunningStats {
            count: 0,
            mean: vec![0.0; dim],
            m2: vec![0.0; dim],
        }
    }

    pub fn add(&mut self, x: impl Iterator<Item = f32>) {
        self.count += 1;
        let n = self.count as f64;
        for ((mean, m2), v) in self.mean.iter_mut().zip(self.m2.iter_mut()).zip(x) {
            let v = v as f64;
            let delta = v - *mean;
            *mean += delta / n;
            *m2 += delta * (v - *mean);
        }
    }

    /// Mean and standard deviation as f32, the deviation floored at `min_std` so constant
    /// dimensions normalize to 0 instead of dividing by zero.
    pub fn mean_std(&self, min_std: f64, mean: &mut [f32], std: &mut [f32]) {
        for (i, (m, s)) in mean.iter_mut().zip(std.iter_mut()).enumerate() {
            *m = self.mean[i] as f32;
            let var = if self.count > 1 {
                self.m2[i] / self.count as f64
            } else {
                0.0
            };
            *s = var.sqrt().max(min_std) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_overwrites_oldest_and_validation_names_the_field() {
        let mut buffer = ReplayBuffer::new(1, 1, 2);
        for k in 0..3 {
            let v = [k as f32];
            let t = Transition {
                observation: &v,
                action: &v,
                reward: k as f32,
                next_observation: &v,
                terminal: false,
            };
            t.validate(1, 1).unwrap();
            buffer.push(&t);
        }
        assert_eq!(buffer.len, 2);
        assert_eq!(buffer.rewards, vec![2.0, 1.0]);
        let bad = [f32::NAN];
        let t = Transition {
            observation: &[0.0],
            action: &[0.0],
            reward: 0.0,
            next_observation: &bad,
            terminal: false,
        };
        let err = t.validate(1, 1).unwrap_err().to_string();
        assert!(
            err.contains("next_observation") && err.contains("NaN"),
            "{err}"
        );
        let err = t.validate(2, 1).unwrap_err().to_string();
        assert!(
            err.contains("observation") && err.contains("expected 2"),
            "{err}"
        );
    }

    #[test]
    fn running_stats_match_two_pass_moments() {
        let mut stats = RunningStats::new(2);
        let data = [[1.0f32, 5.0], [2.0, 5.0], [4.0, 5.0]];
        for row in &data {
            stats.add(row.iter().copied());
        }
        let (mut mean, mut std) = ([0.0; 2], [0.0; 2]);
        stats.mean_std(1e-3, &mut mean, &mut std);
        assert!((mean[0] - 7.0 / 3.0).abs() < 1e-6);
        let var = data
            .iter()
            .map(|r| (r[0] as f64 - 7.0 / 3.0).powi(2))
            .sum::<f64>()
            / 3.0;
        assert!((std[0] as f64 - var.sqrt()).abs() < 1e-6);
        assert_eq!(std[1], 1e-3);
    }
}
