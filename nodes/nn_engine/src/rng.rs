//! The one seeded random number generator behind every random choice of the agent.
//!
//! xoshiro256++ (Blackman and Vigna): four words of state, so a checkpoint stores it exactly and
//! a resumed run draws the very numbers an uninterrupted run would have drawn.

use serde::{Deserialize, Serialize};

/// Below this many values one thread draws all normals of a call.
const PARALLEL_MIN_NORMALS: usize = 1024;

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rng {
    state: [u64; 4],
}

impl Rng {
    /// Expands a 64-bit seed with splitmix64, as the generator's authors recommend.
    pub fn seed_from(seed: u64) -> Self {
        let mut x = seed;
        let mut next = || {
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Rng {
            state: [next(), next(), next(), next()],
        }
    }

    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.state;
        let result = (s[0].wrapping_add(s[3])).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform integer in 0..n (Lemire's multiply-shift with rejection: no modulo bias).
    pub fn below(&mut self, n: usize) -> usize {
        assert!(n > 0, "Rng::below(0)");
        let n = n as u64;
        let threshold = n.wrapping_neg() % n;
        loop {
            let product = (self.next_u64() as u128) * (n as u128);
            if (product as u64) >= threshold {
                return (product >> 64) as usize;
            }
        }
    }

    /// Fills `out` with independent standard normal samples (Box-Muller, both values used).
    /// A long `out` is filled in two halves on two threads, with the second half's generator
    /// advanced past the first half's draws: the same numbers as one thread draws.
    pub fn fill_normal(&mut self, out: &mut [f32]) {
        if out.len() < PARALLEL_MIN_NORMALS {
            return self.fill_normal_serial(out);
        }
        // An even split keeps every pair in one half; a pair draws two words.
        let half = out.len() / 4 * 2;
        let mut second = self.clone();
        for _ in 0..half {
            second.next_u64();
        }
        let (first_half, second_half) = out.split_at_mut(half);
        rayon::join(
            || self.fill_normal_serial(first_half),
            || second.fill_normal_serial(second_half),
        );
        *self = second;
    }

    fn fill_normal_serial(&mut self, out: &mut [f32]) {
        let mut chunks = out.chunks_exact_mut(2);
        for pair in &mut chunks {
            let (a, b) = self.normal_pair();
            pair[0] = a;
            pair[1] = b;
        }
        if let [last] = chunks.into_remainder() {
            *last = self.normal_pair().0;
        }
    }

    /// Draws two words of the stream (one per `uniform`).
    fn normal_pair(&mut self) -> (f32, f32) {
        // 1 - uniform() lies in (0, 1], so the logarithm is finite.
        let radius = (-2.0 * (1.0 - self.uniform()).ln()).sqrt();
        let angle = std::f64::consts::TAU * self.uniform();
        ((radius * angle.cos()) as f32, (radius * angle.sin()) as f32)
    }

    /// Fisher-Yates shuffle.
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.below(i + 1);
            items.swap(i, j);
        }
    }

    /// Uniform in [-bound, bound), for weight initialization.
    pub fn symmetric(&mut self, bound: f32) -> f32 {
        ((2.0 * self.uniform() - 1.0) * bound as f64) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_normals_are_the_numbers_one_thread_draws() {
        for len in [PARALLEL_MIN_NORMALS, 4099, 6150] {
            let (mut split, mut serial) = (Rng::seed_from(3), Rng::seed_from(3));
            let (mut a, mut b) = (vec![0.0f32; len], vec![0.0f32; len]);
            split.fill_normal(&mut a);
            serial.fill_normal_serial(&mut b);
            assert_eq!(a, b, "{len} values");
            assert_eq!(split, serial, "state after {len} values");
        }
    }

    #[test]
    fn same_seed_same_stream_and_normals_have_unit_moments() {
        let mut a = Rng::seed_from(7);
        let mut b = Rng::seed_from(7);
        assert_eq!(a.next_u64(), b.next_u64());
        let mut samples = vec![0.0f32; 100_001];
        a.fill_normal(&mut samples);
        let n = samples.len() as f64;
        let mean = samples.iter().map(|&x| x as f64).sum::<f64>() / n;
        let var = samples
            .iter()
            .map(|&x| (x as f64 - mean).powi(2))
            .sum::<f64>()
            / n;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "var {var}");
        let mut counts = [0usize; 3];
        for _ in 0..30_000 {
            counts[b.below(3)] += 1;
        }
        assert!(
            counts.iter().all(|&c| (9_500..10_500).contains(&c)),
            "{counts:?}"
        );
    }
}
