//! The networks of SAC-EO with their optimizers and preallocated working buffers.

use crate::buffer::{Batch, RunningStats};
use nn_engine::nn::{
    ActView, Activations, Adam, Bounded, Mlp, MlpShape, SampleRows, SquashedGaussian,
};
use nn_engine::rng::Rng;

/// The policy pi_theta: state -> (mean, raw log-std) of a tanh-squashed diagonal Gaussian.
pub struct Actor {
    pub net: Mlp,
    pub opt: Adam,
    pub grads: Vec<f32>,
    /// Gradients of the second half of a batch when two threads split it.
    pub grads_second_half: Vec<f32>,
    pub acts: Activations,
    pub head: SquashedGaussian,
    /// Input rows: the D_b states, then the expert states of D^e_b in split order.
    pub input: Vec<f32>,
    pub noise: Vec<f32>,
    pub d_out: Vec<f32>,
    pub d_action: Vec<f32>,
    pub d_log_prob: Vec<f32>,
}

impl Actor {
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: usize,
        rows: usize,
        lr: f32,
        log_std: Bounded,
        rng: &mut Rng,
    ) -> Self {
        let shape = MlpShape {
            input: obs_dim,
            hidden,
            output: 2 * act_dim,
        };
        let net = Mlp::new(shape, rng);
        let n = shape.param_count();
        Actor {
            net,
            opt: Adam::new(n, lr),
            grads: vec![0.0; n],
            grads_second_half: vec![0.0; n],
            acts: Activations::new(shape, rows),
            head: SquashedGaussian::new(act_dim, rows, log_std),
            input: vec![0.0; rows * obs_dim],
            noise: vec![0.0; rows * act_dim],
            d_out: vec![0.0; rows * 2 * act_dim],
            d_action: vec![0.0; rows * act_dim],
            d_log_prob: vec![0.0; rows],
        }
    }

    /// Forward pass of the first `rows` rows of `self.input`, then the reparameterized sample,
    /// each half of a large batch on its own thread (both are row by row, so the result is
    /// the same as one pass).
    pub fn sample(&mut self, rows: usize) {
        self.sample_rows(rows, false)
    }

    /// [`Actor::sample`] for a sample that is not differentiated (the soft Bellman targets',
    /// the temperature loss's): the same actions and log-probabilities, by
    /// [`Mlp::forward_output_only`]; [`Actor::backward`] cannot follow it.
    pub fn sample_without_backward(&mut self, rows: usize) {
        self.sample_rows(rows, true)
    }

    fn sample_rows(&mut self, rows: usize, output_only: bool) {
        let obs_dim = self.net.shape.input;
        let act_dim = self.head.act_dim;
        let x = &self.input[..rows * obs_dim];
        let noise = &self.noise[..rows * act_dim];
        let net = &self.net;
        let sample_rows = |x: &[f32], mut view: ActView<'_>, head: SampleRows<'_>, noise| {
            if output_only {
                net.forward_output_only(x, view.reborrow());
            } else {
                net.forward(x, view.reborrow());
            }
            head.sample(view.out, noise);
        };
        if rows < PARALLEL_MIN_ROWS {
            return sample_rows(x, self.acts.view(rows), self.head.rows(rows), noise);
        }
        let half = rows / 2;
        let (first, second) = self.acts.view(rows).split_at(half);
        let (head_first, head_second) = self.head.rows(rows).split_at(half);
        let (x_first, x_second) = x.split_at(half * obs_dim);
        let (noise_first, noise_second) = noise.split_at(half * act_dim);
        rayon::join(
            || sample_rows(x_first, first, head_first, noise_first),
            || sample_rows(x_second, second, head_second, noise_second),
        );
    }

    /// Parameter gradients in `self.grads` from `self.d_action` and `self.d_log_prob`
    /// (d loss / d action and d loss / d log pi) for the last `sample(rows)`: back through the
    /// head into `self.d_out`, then through the network, each half of a large batch on its
    /// own thread.
    pub fn backward(&mut self, rows: usize) {
        let obs_dim = self.net.shape.input;
        let out_dim = self.net.shape.output;
        let act_dim = self.head.act_dim;
        let x = &self.input[..rows * obs_dim];
        let (net, head) = (&self.net, &self.head);
        let (d_action, d_log_prob) = (&self.d_action[..rows * act_dim], &self.d_log_prob[..rows]);
        let backward_rows =
            |first_row: usize, view: ActView<'_>, d_out: &mut [f32], grads: &mut [f32]| {
                let rows = first_row..first_row + view.rows;
                head.backward(
                    rows.clone(),
                    &d_action[rows.start * act_dim..rows.end * act_dim],
                    &d_log_prob[rows.clone()],
                    d_out,
                );
                net.backward(
                    &x[rows.start * obs_dim..rows.end * obs_dim],
                    view,
                    d_out,
                    Some((grads, false)),
                    None,
                );
            };
        let d_out = &mut self.d_out[..rows * out_dim];
        if rows < PARALLEL_MIN_ROWS {
            return backward_rows(0, self.acts.view(rows), d_out, &mut self.grads);
        }
        let half = rows / 2;
        let (first, second) = self.acts.view(rows).split_at(half);
        let (d_out_first, d_out_second) = d_out.split_at_mut(half * out_dim);
        let (grads, second_grads) = (&mut self.grads, &mut self.grads_second_half);
        rayon::join(
            || backward_rows(0, first, d_out_first, grads),
            || backward_rows(half, second, d_out_second, second_grads),
        );
        for (g, s) in self.grads.iter_mut().zip(self.grads_second_half.iter()) {
            *g += s;
        }
    }
}

/// Below this many rows one thread does a whole forward/backward pass.
const PARALLEL_MIN_ROWS: usize = 128;

/// Forward pass with the rows split over two threads (LayerNorm is per row, so the result is
/// identical to one pass).
pub fn forward_parallel(net: &Mlp, x: &[f32], view: ActView<'_>) {
    let rows = view.rows;
    if rows < PARALLEL_MIN_ROWS {
        net.forward(x, view);
        return;
    }
    let half = rows / 2;
    let input = net.shape.input;
    let (first, second) = view.split_at(half);
    rayon::join(
        || net.forward(&x[..half * input], first),
        || net.forward(&x[half * input..rows * input], second),
    );
}

/// One soft Q-function Q_psi(s, a) with its target Q_psibar.
pub struct Critic {
    pub net: Mlp,
    pub target: Mlp,
    pub opt: Adam,
    pub grads: Vec<f32>,
    pub acts: Activations,
    pub d_q: Vec<f32>,
    /// d loss / d action of the last action-gradient pass: for the rows of `min_rows`, in
    /// that order, or for every row (row r at r) when both critics' gradients were wanted.
    pub d_action: Vec<f32>,
    /// Rows of the last policy batch where this critic gives min(Q_1, Q_2), ascending.
    pub min_rows: Vec<usize>,
    /// 0, 1, 2, ..: the rows of an action-gradient pass over every row.
    pub every_row: Vec<usize>,
}

impl Critic {
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: usize,
        rows: usize,
        lr: f32,
        rng: &mut Rng,
    ) -> Self {
        let OneOutputNet {
            net,
            opt,
            grads,
            acts,
            d_out,
        } = OneOutputNet::new(obs_dim + act_dim, hidden, rows, lr, rng);
        Critic {
            target: net.clone(),
            net,
            opt,
            grads,
            acts,
            d_q: d_out,
            d_action: vec![0.0; rows * act_dim],
            min_rows: Vec::with_capacity(rows),
            every_row: (0..rows).collect(),
        }
    }
}

/// A network of `input` values to one, with its Adam and the buffers of one gradient pass over
/// `rows` rows: what a critic and the reward model are built from.
pub struct OneOutputNet {
    pub net: Mlp,
    pub opt: Adam,
    pub grads: Vec<f32>,
    pub acts: Activations,
    /// d loss / d output of each row.
    pub d_out: Vec<f32>,
}

impl OneOutputNet {
    pub fn new(input: usize, hidden: usize, rows: usize, lr: f32, rng: &mut Rng) -> Self {
        let shape = MlpShape {
            input,
            hidden,
            output: 1,
        };
        let net = Mlp::new(shape, rng);
        let n = shape.param_count();
        OneOutputNet {
            net,
            opt: Adam::new(n, lr),
            grads: vec![0.0; n],
            acts: Activations::new(shape, rows),
            d_out: vec![0.0; rows],
        }
    }
}

/// The reward model r_omega(s', a) of `expert_replay_fraction` (not in the paper): regresses the
/// reward of a stored transition on the state it reached and the action that reached it (the
/// inputs dm_control's and most robots' rewards are computed from), so that expert pairs, which
/// carry no reward, can be labeled with one.
pub struct RewardModel {
    pub fit: OneOutputNet,
    /// Input rows [s', a]: of D_b while it learns, of the expert rows while it labels them.
    pub input: Vec<f32>,
    /// How many rows of each D_b become expert transitions.
    pub expert_rows: usize,
}

impl RewardModel {
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: usize,
        rows: usize,
        expert_rows: usize,
        lr: f32,
        rng: &mut Rng,
    ) -> Self {
        RewardModel {
            fit: OneOutputNet::new(obs_dim + act_dim, hidden, rows, lr, rng),
            input: vec![0.0; rows * (obs_dim + act_dim)],
            expert_rows,
        }
    }
}

/// A Gaussian forward model m_phi(s, a) = N(mu, diag Sigma) of the normalized state delta.
pub struct ForwardModel {
    pub net: Mlp,
    pub opt: Adam,
    pub grads: Vec<f32>,
    pub acts: Activations,
    /// Normalized inputs [s, a] of the expert rows in flight (expert term, delta_max).
    pub input: Vec<f32>,
    /// Expert next states s^e_t+1 of this model's half of D^e_b.
    pub target: Vec<f32>,
    /// Each of those rows' weight in the MSE: its state's trust (1 under the paper's rule).
    pub row_weight: Vec<f32>,
    pub d_out: Vec<f32>,
    pub d_action: Vec<f32>,
}

impl ForwardModel {
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: usize,
        rows: usize,
        lr: f32,
        rng: &mut Rng,
    ) -> Self {
        let shape = MlpShape {
            input: obs_dim + act_dim,
            hidden,
            output: 2 * obs_dim,
        };
        let net = Mlp::new(shape, rng);
        let n = shape.param_count();
        ForwardModel {
            net,
            opt: Adam::new(n, lr),
            grads: vec![0.0; n],
            acts: Activations::new(shape, rows),
            input: vec![0.0; rows * (obs_dim + act_dim)],
            target: vec![0.0; rows * obs_dim],
            row_weight: vec![1.0; rows],
            d_out: vec![0.0; rows * 2 * obs_dim],
            d_action: vec![0.0; rows * act_dim],
        }
    }
}

/// The models' input and target normalization, frozen from the running statistics of D^m at
/// the start of each trajectory (so one trajectory trains and uses the models with one scale).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Normalizer {
    pub input_mean: Vec<f32>,
    pub input_std: Vec<f32>,
    pub delta_mean: Vec<f32>,
    pub delta_std: Vec<f32>,
}

/// Standard deviations below this are treated as this (constant dimensions normalize to 0).
const MIN_STD: f64 = 1e-4;

impl Normalizer {
    pub fn identity(obs_dim: usize, act_dim: usize) -> Self {
        Normalizer {
            input_mean: vec![0.0; obs_dim + act_dim],
            input_std: vec![1.0; obs_dim + act_dim],
            delta_mean: vec![0.0; obs_dim],
            delta_std: vec![1.0; obs_dim],
        }
    }

    pub fn freeze(&mut self, input_stats: &RunningStats, delta_stats: &RunningStats) {
        if input_stats.count < 2 {
            return;
        }
        input_stats.mean_std(MIN_STD, &mut self.input_mean, &mut self.input_std);
        delta_stats.mean_std(MIN_STD, &mut self.delta_mean, &mut self.delta_std);
    }

    /// Writes the normalized [s, a] into `out`.
    pub fn input(&self, state: &[f32], action: &[f32], out: &mut [f32]) {
        for (k, (&v, o)) in state.iter().chain(action).zip(out.iter_mut()).enumerate() {
            *o = (v - self.input_mean[k]) / self.input_std[k];
        }
    }
}

/// The expert observations D^e: consecutive state vectors per trajectory.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExpertSet {
    /// All states, row-major.
    pub states: Vec<f32>,
    /// Row index t of every pair (s_t, s_t+1) inside one trajectory.
    pub pairs: Vec<usize>,
    /// Row where each trajectory starts.
    pub trajectory_starts: Vec<usize>,
}

impl ExpertSet {
    pub fn state_count(&self, obs_dim: usize) -> usize {
        self.states.len() / obs_dim
    }
}

/// Model training mini-batches, gathered from D^m and normalized once for both models.
pub struct ModelStaging {
    pub batch: Batch,
    pub input: Vec<f32>,
    pub target: Vec<f32>,
}

impl ModelStaging {
    pub fn new(obs_dim: usize, act_dim: usize, rows: usize) -> Self {
        ModelStaging {
            batch: Batch::new(obs_dim, act_dim, rows),
            input: vec![0.0; rows * (obs_dim + act_dim)],
            target: vec![0.0; rows * obs_dim],
        }
    }
}

/// The working buffers of the models' fit and of the trust in them, allocated once: the
/// shuffles of D^m (one per model when their mini-batches are independent), their staged
/// mini-batches, and the reference disagreements on D^m.
pub struct ModelWork {
    pub order: Vec<usize>,
    pub second_order: Vec<usize>,
    pub staging: ModelStaging,
    pub second: ModelStaging,
    pub reference: Vec<f32>,
}

impl ModelWork {
    pub fn new(obs_dim: usize, act_dim: usize, rows: usize, capacity: usize) -> Self {
        ModelWork {
            order: Vec::with_capacity(capacity),
            second_order: Vec::with_capacity(capacity),
            staging: ModelStaging::new(obs_dim, act_dim, rows),
            second: ModelStaging::new(obs_dim, act_dim, rows),
            reference: Vec::with_capacity(crate::algorithm::REFERENCE_TRANSITIONS),
        }
    }
}
