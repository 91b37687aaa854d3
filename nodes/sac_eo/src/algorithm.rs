//! Algorithm 1 of the paper (SAC-EO), line by line, with the names of the paper.
//!
//! `start_trajectory` is lines 3-6 (once per trajectory k), `update_step` is lines 12-18 (once
//! per environment step). Lines 8-11 (act, step, store in D and D^m) are the caller's:
//! [`SacEo::act`] and [`SacEo::store_transition`]. The loss functions below are public so the
//! gradient oracle (examples/oracle_dump.rs) checks exactly the code the update runs.

use crate::agent::{ActorLoss, Partner, SacEo};
use crate::buffer::{Batch, ReplayBuffer};
use crate::config::{
    Actors, BellmanTargets, CriticTrust, Disagreement, ExpertErrorUnits, ExpertPull,
    ExpertWeighting, ModelBatches, PolicyLossScale, StateWeights,
};
use crate::parts::{
    forward_parallel, Actor, Critic, ExpertSet, ForwardModel, ModelStaging, ModelWork, Normalizer,
    RewardModel,
};
use nn_engine::nn::{
    gaussian_nll, polyak, Activations, Bounded, InputGrad, Mlp, RowsBackward, SquashedGaussian,
};
use nn_engine::rng::Rng;

impl SacEo {
    /// Algorithm 1, lines 3-6: call at the start of every trajectory (episode).
    pub fn start_trajectory(&mut self) {
        self.counters.trajectories += 1;
        let components = self.config.components();
        let pool = self.pool.clone();
        crate::agent::run_with_polling_workers(&pool, || {
            if self.uses_models() {
                // Line 3: train models m_phi1 and m_phi2 on D^m via maximum likelihood.
                self.normalizer
                    .freeze(&self.model_input_stats, &self.model_delta_stats);
                self.diagnostics.model_nll = train_models(
                    &mut self.models,
                    &self.normalizer,
                    &self.model_buffer,
                    &mut self.model_training,
                    &mut self.rng,
                    ModelTraining {
                        epochs: self.config.model_epochs,
                        batch_size: self.config.model_batch_size,
                        log_var: self.log_var,
                        batches: components.model_batches,
                    },
                );
                // Line 4: delta_max = max over s in D^e of ||m_phi1(s, pi(s)) - m_phi2(s, pi(s))||.
                self.delta_max = match components.disagreement {
                    Disagreement::Max => delta_max(
                        &mut self.actor,
                        &mut self.models,
                        &self.normalizer,
                        &self.expert,
                    ),
                    Disagreement::Relative => {
                        let count = self.expert.state_count(self.obs_dim);
                        self.expert_trust.resize(count, 0.0);
                        let trust = expert_trust(
                            &mut self.actor,
                            &mut self.models,
                            &self.normalizer,
                            &self.expert,
                            &self.model_buffer,
                            &mut self.model_training,
                            &mut self.rng,
                            components.beta,
                            self.config.trust_exponent,
                            &mut self.expert_trust,
                        );
                        self.diagnostics.reference_disagreement = trust.reference;
                        self.diagnostics.expert_disagreement = trust.expert_median;
                        self.median_trust = trust.median_trust;
                        trust.delta_max
                    }
                };
            }
        });
        // Line 5: eps_k = 1 / (1 + beta * delta_max); under the scale-free rule, the trust of
        // the median expert state, 1 / (1 + (beta d_median / d_ref)^p), at least min_eps.
        self.eps_k = match self.config.expert_weighting {
            _ if self.expert.pairs.is_empty() => 0.0,
            ExpertWeighting::Adaptive => match components.disagreement {
                Disagreement::Max => 1.0 / (1.0 + components.beta * self.delta_max),
                Disagreement::Relative => self.median_trust.max(self.config.min_eps),
            },
            ExpertWeighting::Fixed => self.config.fixed_eps,
            ExpertWeighting::Sac => 0.0,
        };
        // Two actors: the partner's eps_k, and under Actors::ChosenByReturn which actor acts
        // this trajectory.
        let has_expert = !self.expert.pairs.is_empty();
        if let Some(partner) = &mut self.partner {
            partner.eps = if has_expert {
                self.config.partner_eps
            } else {
                0.0
            };
            if components.actors == Actors::ChosenByReturn {
                let judged = has_expert && self.ready_to_update();
                self.actor_choice
                    .start_trajectory(judged, self.config.choice_rule());
            }
        }
        // Line 6: sample a mini-batch of expert states from D^e into D^e_b.
        if !self.expert.pairs.is_empty() {
            for slot in self.expert_batch.iter_mut() {
                *slot = self.expert.pairs[self.rng.below(self.expert.pairs.len())];
            }
        }
    }

    /// Algorithm 1, lines 12-18, with D_b and all noise drawn from the agent's generator.
    pub(crate) fn update_step(&mut self) {
        let (obs_dim, act_dim) = (self.obs_dim, self.act_dim);
        let rows = self.config.batch_size;
        let alpha = self.log_alpha.exp();

        // Line 12: sample a mini-batch of environment data from D into D_b.
        self.replay.sample(&mut self.rng, &mut self.batch);
        // Not in the paper (`expert_replay_fraction`): the reward model learns from D_b, then
        // labels the expert transitions that take D_b's last rows.
        if let Some(reward_model) = self
            .reward_model
            .as_mut()
            .filter(|_| !self.expert.pairs.is_empty())
        {
            reward_model_step(reward_model, &self.batch);
            mix_in_expert_transitions(
                &self.expert,
                &mut self.actor,
                reward_model,
                &mut self.rng,
                &mut self.batch,
            );
        }

        // Line 13: split D^e_b randomly into D^e_b,1 and D^e_b,2 (the two halves of a shuffle).
        let partner_learns = self.partner.is_some() && !self.expert.pairs.is_empty();
        let partner_eps = self.partner.as_ref().map_or(0.0, |partner| partner.eps);
        if self.eps_k > 0.0 || (partner_learns && partner_eps > 0.0) {
            self.rng.shuffle(&mut self.expert_batch);
        }

        // Line 14: psi_i <- psi_i - lambda_Q grad J_Q(psi_i, D_b) for i in {1, 2}. With two
        // actors the soft Bellman targets are the partner's, whichever actor
        // acts: its share of J_pi stays 1 - partner_eps, so the critics learn the values of a
        // policy that improves on them, not of one that swings between SAC and cloning through
        // the models as the trust does (targets that followed the preferred actor kept both
        // actors at SAC's level on walker-stand: docs/experiments/scale-free/rounds.md, round 5).
        let (target_actor, target_alpha) = match &mut self.partner {
            Some(partner) if partner_learns => (&mut partner.actor, partner.log_alpha.exp()),
            _ => (&mut self.actor, alpha),
        };
        self.rng
            .fill_normal(&mut target_actor.noise[..rows * act_dim]);
        soft_bellman_targets(
            target_actor,
            &mut self.critics,
            &self.batch,
            target_alpha,
            self.config.gamma,
            &mut self.critic_input,
            &mut self.bellman_target,
        );
        if partner_learns && self.config.components().bellman_targets == BellmanTargets::BetterActor
        {
            self.rng
                .fill_normal(&mut self.actor.noise[..rows * act_dim]);
            soft_bellman_targets(
                &mut self.actor,
                &mut self.critics,
                &self.batch,
                alpha,
                self.config.gamma,
                &mut self.critic_input,
                &mut self.other_bellman_target,
            );
            for (y, other) in self
                .bellman_target
                .iter_mut()
                .zip(&self.other_bellman_target)
            {
                *y = y.max(*other);
            }
        }
        concat_rows(
            &self.batch.observations,
            obs_dim,
            &self.batch.actions,
            act_dim,
            &mut self.critic_input,
        );
        // Line 18 (psibar_i <- tau psi_i + (1 - tau) psibar_i) runs right after each critic's
        // step, on its thread: nothing after line 14 reads the target critics.
        let [critic_1, critic_2] = &mut self.critics;
        let (input, target, tau) = (&self.critic_input, &self.bellman_target, self.config.tau);
        let (j_q1, j_q2) = rayon::join(
            || critic_step(critic_1, input, target, tau),
            || critic_step(critic_2, input, target, tau),
        );
        self.diagnostics.critic_loss = [j_q1, j_q2];

        // Lines 15-17 for the actor, then for the partner at its own eps_k: for its turn, its
        // actor and temperature stand where the first actor's are.
        let (loss, j_alpha) = self.policy_step(self.eps_k);
        self.diagnostics.actor = loss;
        self.diagnostics.alpha_loss = j_alpha;
        if let Some(mut partner) = self.partner.take_if(|_| partner_learns) {
            self.swap_actor(&mut partner);
            let (loss, _) = self.policy_step(partner.eps);
            self.swap_actor(&mut partner);
            self.partner = Some(partner);
            self.diagnostics.partner_actor = loss;
        }

        self.counters.updates += 1;
    }

    /// Algorithm 1, lines 15-17 for `self.actor` and its temperature at expert weight `eps`,
    /// with D_b and D^e_b as lines 12-13 left them. Returns L_theta's parts and J(alpha).
    fn policy_step(&mut self, eps: f32) -> (ActorLoss, f32) {
        let (obs_dim, act_dim) = (self.obs_dim, self.act_dim);
        let rows = self.config.batch_size;
        let alpha = self.log_alpha.exp();
        let components = self.config.components();
        let expert_rows = if eps > 0.0 {
            self.expert_batch.len()
        } else {
            0
        };

        // Line 15: L_theta = (1 - eps_k) J_pi(theta, D_b)
        //                    + eps_k * (MSE(phi_1, theta, D^e_b,1) + MSE(phi_2, theta, D^e_b,2)) / 2.
        self.actor.input[..rows * obs_dim].copy_from_slice(&self.batch.observations);
        gather_expert_batch(
            &self.expert,
            &self.expert_batch[..expert_rows],
            match components.state_weights {
                StateWeights::Trust => &self.expert_trust,
                StateWeights::Uniform => &[],
            },
            obs_dim,
            &mut self.actor.input[rows * obs_dim..],
            &mut self.models,
        );
        self.rng
            .fill_normal(&mut self.actor.noise[..(rows + expert_rows) * act_dim]);
        let loss = actor_loss_and_grads(
            &mut self.actor,
            &mut self.critics,
            &mut self.models,
            &self.normalizer,
            rows,
            expert_rows,
            alpha,
            eps,
            LossUnits {
                expert_error: components.expert_error_units,
                policy_loss: components.policy_loss_scale,
                expert_pull: components.expert_pull,
                critic_trust: components.critic_trust,
            },
            &mut self.critic_input,
        );

        // Line 16: theta <- theta - lambda_pi grad_theta L_theta.
        self.actor
            .opt
            .apply(&mut self.actor.net.params, &self.actor.grads);

        // Line 17: alpha <- alpha - lambda grad_alpha J(alpha, D_b), with a ~ pi_theta(s_t) from
        // the updated policy (log alpha is the learned parameter).
        self.actor.input[..rows * obs_dim].copy_from_slice(&self.batch.observations);
        self.rng
            .fill_normal(&mut self.actor.noise[..rows * act_dim]);
        self.actor.sample_without_backward(rows);
        let (j_alpha, d_log_alpha) = alpha_loss_and_grad(
            self.log_alpha,
            &self.actor.head.log_prob[..rows],
            self.target_entropy,
        );
        self.alpha_opt
            .apply(std::slice::from_mut(&mut self.log_alpha), &[d_log_alpha]);
        (loss, j_alpha)
    }

    /// Exchanges the first actor and its temperature with `partner`'s.
    fn swap_actor(&mut self, partner: &mut Partner) {
        std::mem::swap(&mut self.actor, &mut partner.actor);
        std::mem::swap(&mut self.log_alpha, &mut partner.log_alpha);
        std::mem::swap(&mut self.alpha_opt, &mut partner.alpha_opt);
    }

    fn uses_models(&self) -> bool {
        self.config.expert_weighting != ExpertWeighting::Sac && !self.expert.pairs.is_empty()
    }
}

/// Row-wise concatenation [a, b] into `out`.
pub fn concat_rows(a: &[f32], a_cols: usize, b: &[f32], b_cols: usize, out: &mut [f32]) {
    let cols = a_cols + b_cols;
    for ((row, a_row), b_row) in out
        .chunks_exact_mut(cols)
        .zip(a.chunks_exact(a_cols))
        .zip(b.chunks_exact(b_cols))
    {
        row[..a_cols].copy_from_slice(a_row);
        row[a_cols..].copy_from_slice(b_row);
    }
}

/// Copies the expert states s^e_t of `pairs` into `states` (actor input rows), their
/// successors s^e_t+1 into the target rows of model 1 (first half) and model 2 (second half),
/// and each state's trust (1 where `trust` has none) into the models' row weights.
pub fn gather_expert_batch(
    expert: &ExpertSet,
    pairs: &[usize],
    trust: &[f32],
    obs_dim: usize,
    states: &mut [f32],
    models: &mut [ForwardModel; 2],
) {
    let first_half = pairs.len() / 2;
    for (k, &t) in pairs.iter().enumerate() {
        states[k * obs_dim..(k + 1) * obs_dim]
            .copy_from_slice(&expert.states[t * obs_dim..(t + 1) * obs_dim]);
        let (model, row) = if k < first_half {
            (&mut models[0], k)
        } else {
            (&mut models[1], k - first_half)
        };
        model.target[row * obs_dim..(row + 1) * obs_dim]
            .copy_from_slice(&expert.states[(t + 1) * obs_dim..(t + 2) * obs_dim]);
        model.row_weight[row] = trust.get(t).copied().unwrap_or(1.0);
    }
}

/// y = r + gamma (1 - terminal) (min_i Q_psibar_i(s', a') - alpha log pi(a' | s')),
/// a' ~ pi_theta(s') with the noise already in `actor.noise`.
pub fn soft_bellman_targets(
    actor: &mut Actor,
    critics: &mut [Critic; 2],
    batch: &Batch,
    alpha: f32,
    gamma: f32,
    next_input: &mut [f32],
    y: &mut [f32],
) {
    let rows = batch.rows;
    let (obs_dim, act_dim) = (actor.net.shape.input, actor.head.act_dim);
    actor.input[..rows * obs_dim].copy_from_slice(&batch.next_observations);
    actor.sample_without_backward(rows);
    concat_rows(
        &batch.next_observations,
        obs_dim,
        &actor.head.action[..rows * act_dim],
        act_dim,
        next_input,
    );
    let [c1, c2] = critics;
    let x = &*next_input;
    rayon::join(
        || c1.target.forward_output_only(x, c1.acts.view(rows)),
        || c2.target.forward_output_only(x, c2.acts.view(rows)),
    );
    let (q1, q2) = (c1.acts.output(rows), c2.acts.output(rows));
    for r in 0..rows {
        let v_next = q1[r].min(q2[r]) - alpha * actor.head.log_prob[r];
        y[r] = batch.rewards[r] + gamma * (1.0 - batch.terminals[r]) * v_next;
    }
}

/// J_Q(psi, D_b) = mean 0.5 (Q_psi(s, a) - y)^2 and its gradient in `critic.grads`.
pub fn critic_loss_and_grads(critic: &mut Critic, input: &[f32], y: &[f32]) -> f32 {
    half_squared_error_and_grads(
        &critic.net,
        &mut critic.acts,
        &mut critic.d_q,
        &mut critic.grads,
        input,
        y,
    )
}

/// mean 0.5 (f(x) - y)^2 over the rows of `y` for a network with one output, and its gradient
/// in `grads`.
fn half_squared_error_and_grads(
    net: &Mlp,
    acts: &mut Activations,
    d_out: &mut [f32],
    grads: &mut [f32],
    input: &[f32],
    y: &[f32],
) -> f32 {
    let rows = y.len();
    let mut loss = 0.0f64;
    net.forward_backward(
        input,
        acts.view(rows),
        &mut d_out[..rows],
        grads,
        |first_row, q, d_q| {
            for ((&q, &y), d_q) in q.iter().zip(&y[first_row..]).zip(d_q) {
                let err = q - y;
                loss += 0.5 * (err * err) as f64;
                *d_q = err / rows as f32;
            }
        },
    );
    (loss / rows as f64) as f32
}

/// One step of the reward model on D_b: r_omega(s', a) regressed on r. Returns its loss.
pub fn reward_model_step(model: &mut RewardModel, batch: &Batch) -> f32 {
    let act_dim = batch.actions.len() / batch.rows;
    let obs_dim = model.fit.net.shape.input - act_dim;
    let input = &mut model.input[..batch.rows * (obs_dim + act_dim)];
    concat_rows(
        &batch.next_observations,
        obs_dim,
        &batch.actions,
        act_dim,
        input,
    );
    let loss = half_squared_error_and_grads(
        &model.fit.net,
        &mut model.fit.acts,
        &mut model.fit.d_out,
        &mut model.fit.grads,
        &model.input[..batch.rows * (obs_dim + act_dim)],
        &batch.rewards,
    );
    model
        .fit
        .opt
        .apply(&mut model.fit.net.params, &model.fit.grads);
    loss
}

/// Replaces the last `model.expert_rows` rows of D_b with expert transitions drawn uniformly
/// from D^e: (s^e_t, a_hat, r_hat, s^e_t+1), not terminal, with a_hat = tanh(mean) of `actor`
/// at s^e_t and r_hat = r_omega(s^e_t+1, a_hat).
pub fn mix_in_expert_transitions(
    expert: &ExpertSet,
    actor: &mut Actor,
    model: &mut RewardModel,
    rng: &mut Rng,
    batch: &mut Batch,
) {
    let (obs_dim, act_dim) = (actor.net.shape.input, actor.head.act_dim);
    let (rows, first) = (model.expert_rows, batch.rows - model.expert_rows);
    for row in first..batch.rows {
        let t = expert.pairs[rng.below(expert.pairs.len())];
        batch.observations[row * obs_dim..(row + 1) * obs_dim]
            .copy_from_slice(&expert.states[t * obs_dim..(t + 1) * obs_dim]);
        batch.next_observations[row * obs_dim..(row + 1) * obs_dim]
            .copy_from_slice(&expert.states[(t + 1) * obs_dim..(t + 2) * obs_dim]);
        batch.terminals[row] = 0.0;
    }
    let states = &batch.observations[first * obs_dim..];
    actor.net.forward_output_only(states, actor.acts.view(rows));
    let actions = &mut batch.actions[first * act_dim..];
    SquashedGaussian::mean_action(actor.acts.output(rows), act_dim, actions);
    let input = &mut model.input[..rows * (obs_dim + act_dim)];
    concat_rows(
        &batch.next_observations[first * obs_dim..],
        obs_dim,
        actions,
        act_dim,
        input,
    );
    model.fit.net.forward_output_only(
        &model.input[..rows * (obs_dim + act_dim)],
        model.fit.acts.view(rows),
    );
    batch.rewards[first..].copy_from_slice(model.fit.acts.output(rows));
}

/// Line 14 for one critic, then its line 18 (Polyak averaging into its target).
fn critic_step(critic: &mut Critic, input: &[f32], y: &[f32], tau: f32) -> f32 {
    let loss = critic_loss_and_grads(critic, input, y);
    critic.opt.apply(&mut critic.net.params, &critic.grads);
    polyak(&mut critic.target.params, &critic.net.params, tau);
    loss
}

/// How the two terms of L_theta are measured and weighed (the paper: both raw).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LossUnits {
    pub expert_error: ExpertErrorUnits,
    pub policy_loss: PolicyLossScale,
    pub expert_pull: ExpertPull,
    pub critic_trust: CriticTrust,
}

/// The divisor of J_pi under `PolicyLossScale::MeanAbsQ`: mean |min Q|, at least 1 so that the
/// near-zero values of a fresh critic do not blow J_pi up.
const MIN_J_PI_SCALE: f64 = 1.0;

/// L_theta (Algorithm 1 line 15) and its gradient in `actor.grads`.
///
/// Expects `actor.input` to hold `data_rows` states of D_b followed by `expert_rows` expert
/// states (first half for model 1, second half for model 2, whose `target` rows hold the expert
/// next states), and `actor.noise` the noise of all those rows. The critics and models are
/// differentiated with respect to the action only; their parameters are not touched.
#[allow(clippy::too_many_arguments)]
pub fn actor_loss_and_grads(
    actor: &mut Actor,
    critics: &mut [Critic; 2],
    models: &mut [ForwardModel; 2],
    normalizer: &Normalizer,
    data_rows: usize,
    expert_rows: usize,
    alpha: f32,
    eps: f32,
    units: LossUnits,
    critic_input: &mut [f32],
) -> ActorLoss {
    let (obs_dim, act_dim) = (actor.net.shape.input, actor.head.act_dim);
    let rows = data_rows + expert_rows;
    actor.sample(rows);

    // J_pi(theta, D_b) = mean(alpha log pi(a|s) - min_i Q_psi_i(s, a)), a ~ pi_theta(s).
    concat_rows(
        &actor.input[..data_rows * obs_dim],
        obs_dim,
        &actor.head.action[..data_rows * act_dim],
        act_dim,
        critic_input,
    );
    let [c1, c2] = critics;
    let x = &*critic_input;
    rayon::join(
        || c1.net.forward(x, c1.acts.view(data_rows)),
        || c2.net.forward(x, c2.acts.view(data_rows)),
    );
    let mut j_pi = 0.0f64;
    let mut log_pi_sum = 0.0f64;
    let mut q_sum = 0.0f64;
    let mut q_abs_sum = 0.0f64;
    {
        let (q1, q2) = (c1.acts.output(data_rows), c2.acts.output(data_rows));
        c1.min_rows.clear();
        c2.min_rows.clear();
        for r in 0..data_rows {
            let first_is_min = q1[r] <= q2[r];
            let q = if first_is_min { q1[r] } else { q2[r] };
            let log_pi = actor.head.log_prob[r];
            j_pi += (alpha * log_pi - q) as f64;
            log_pi_sum += log_pi as f64;
            q_sum += q as f64;
            q_abs_sum += q.abs() as f64;
            if first_is_min {
                c1.min_rows.push(r);
            } else {
                c2.min_rows.push(r);
            }
        }
    }
    // J_pi's scale only sets its weight against the expert term: with none (eps_k = 0, SAC)
    // J_pi stays as SAC has it.
    let j_pi_scale = match units.policy_loss {
        PolicyLossScale::MeanAbsQ if eps > 0.0 => {
            (q_abs_sum / data_rows as f64).max(MIN_J_PI_SCALE) as f32
        }
        PolicyLossScale::Raw | PolicyLossScale::MeanAbsQ => 1.0,
    };
    let j_pi_weight = (1.0 - eps) / j_pi_scale;
    // Balanced and AtLeast: both terms' action gradients are taken at weight 1 and weighed by
    // their pulls afterwards (so eps_k = 1, modified BCO, still measures J_pi's pull).
    let rescaled = units.expert_pull != ExpertPull::Raw;
    let (critic_weight, expert_weight) = if rescaled {
        (1.0 / j_pi_scale, 1.0)
    } else {
        (j_pi_weight, eps)
    };
    let d_min_q = -critic_weight / data_rows as f32;
    // CriticTrust::Agreement needs both critics' action gradients on every row; J_pi only the
    // smaller one's on each (the other's gradient there is exactly zero in it).
    let both_critics = units.critic_trust == CriticTrust::Agreement && eps > 0.0;

    // MSE(phi_i, theta, D^e_b,i) = sum ||s_hat - s^e_t+1||^2 / N_i, s_hat the mean of
    // m_phi_i(s^e_t, a), a ~ pi_theta(s^e_t).
    let first_half = expert_rows / 2;
    let expert_halves = [
        (data_rows, first_half),
        (data_rows + first_half, expert_rows - first_half),
    ];
    let [m1, m2] = models;
    // d min(Q_1, Q_2) / d a is d Q_i / d a of the smaller one, so each critic's backward pass
    // runs on its own rows only (the others' gradient is exactly zero), reading them where the
    // forward pass left them, and the rows of both are split evenly over the two threads (the
    // backward pass is row by row here).
    let (rows_1, rows_2): (&[usize], &[usize]) = if both_critics {
        (&c1.every_row[..data_rows], &c2.every_row[..data_rows])
    } else {
        (&c1.min_rows, &c2.min_rows)
    };
    let (n1, n2) = (rows_1.len(), rows_2.len());
    c1.d_q[..n1].fill(d_min_q);
    c2.d_q[..n2].fill(d_min_q);
    let first_split = n1.min((n1 + n2) / 2);
    let second_split = (n1 + n2) / 2 - first_split;
    let (c1_first, c1_second) = c1
        .acts
        .rows_backward(&rows_1[..first_split], &rows_1[first_split..]);
    let (c2_first, c2_second) = c2
        .acts
        .rows_backward(&rows_2[..second_split], &rows_2[second_split..]);
    let (d_q1_first, d_q1_second) = c1.d_q[..n1].split_at(first_split);
    let (d_q2_first, d_q2_second) = c2.d_q[..n2].split_at(second_split);
    let (d_a1_first, d_a1_second) = c1.d_action[..n1 * act_dim].split_at_mut(first_split * act_dim);
    let (d_a2_first, d_a2_second) =
        c2.d_action[..n2 * act_dim].split_at_mut(second_split * act_dim);
    let (net_1, net_2) = (&c1.net, &c2.net);
    let action_gradient = |net: &Mlp, part: RowsBackward<'_>, d_q: &[f32], d_action: &mut [f32]| {
        net.backward_rows(
            part,
            d_q,
            InputGrad {
                first_column: obs_dim,
                out: d_action,
            },
        )
    };
    let head = &actor.head;
    let states = &actor.input;
    let expert_term = |model: &mut ForwardModel, (start, n): (usize, usize)| {
        if n == 0 {
            return 0.0;
        }
        expert_state_matching(
            model,
            normalizer,
            &states[start * obs_dim..(start + n) * obs_dim],
            &head.action[start * act_dim..(start + n) * act_dim],
            expert_weight,
            units.expert_error,
        )
    };
    let (mse_1, mse_2) = rayon::join(
        || {
            action_gradient(net_1, c1_first, d_q1_first, d_a1_first);
            action_gradient(net_2, c2_first, d_q2_first, d_a2_first);
            expert_term(m1, expert_halves[0])
        },
        || {
            action_gradient(net_1, c1_second, d_q1_second, d_a1_second);
            action_gradient(net_2, c2_second, d_q2_second, d_a2_second);
            expert_term(m2, expert_halves[1])
        },
    );

    // How hard each term pulls as computed: the sum over rows of ||d term / d a||.
    let norm = |gradient: &[f32]| gradient.iter().map(|g| g * g).sum::<f32>().sqrt();
    // Where `critic.d_action` holds row r's gradient of the smaller critic, the position-th of
    // its min_rows.
    let own = |position: usize, r: usize| if both_critics { r } else { position };
    let mut pull = [0.0f32; 2];
    for critic in [&*c1, &*c2] {
        for (position, &r) in critic.min_rows.iter().enumerate() {
            let own = own(position, r);
            pull[0] += norm(&critic.d_action[own * act_dim..(own + 1) * act_dim]);
        }
    }
    for (model, (_, n)) in [&*m1, &*m2].into_iter().zip(expert_halves) {
        pull[1] += model.d_action[..n * act_dim]
            .chunks_exact(act_dim)
            .map(norm)
            .sum::<f32>();
    }
    // Balanced pull: each term divided by its own pull and weighted (1 - eps_k) and eps_k
    // (constants of the step), so their ratio is eps_k / (1 - eps_k) and their sum 1: the
    // gradient's scale never follows the other term's (J_pi's pull swings from update to
    // update with a young critic, and Adam would follow it). AtLeast: the expert term with
    // eps_k of the stronger of the two, so that ratio is a floor. The paper: as is. eps_k = 0
    // is SAC under every rule: J_pi as SAC has it.
    let share = |weight: f32, pull: f32| if pull > 0.0 { weight / pull } else { 0.0 };
    let (j_pi_factor, expert_factor) = match units.expert_pull {
        ExpertPull::Raw => (1.0, 1.0),
        ExpertPull::Balanced if eps == 0.0 => (1.0, 0.0),
        ExpertPull::Balanced => (share(1.0 - eps, pull[0]), share(eps, pull[1])),
        ExpertPull::AtLeast if pull[1] > 0.0 => (1.0 - eps, eps * (pull[0] / pull[1]).max(1.0)),
        ExpertPull::AtLeast => (1.0 - eps, eps),
    };
    // CriticTrust::Agreement: J_pi (its entropy part too) weighted by how far the two critics
    // agree on the direction of its pull, the cosine of their action gradients over the batch:
    // a critic that has not learned yet (two of them, initialized apart, fitted to nothing
    // informative) gives the expert term the lead, as eps_k = 1 would.
    let critic_agreement = if both_critics {
        let (g1, g2) = (
            &c1.d_action[..data_rows * act_dim],
            &c2.d_action[..data_rows * act_dim],
        );
        let dot: f64 = g1.iter().zip(g2).map(|(a, b)| (a * b) as f64).sum();
        let norms = (norm(g1) as f64) * (norm(g2) as f64);
        if norms > 0.0 {
            (dot / norms).max(0.0) as f32
        } else {
            0.0
        }
    } else {
        1.0
    };
    let j_pi_factor = j_pi_factor * critic_agreement;

    // d L_theta / d a and d L_theta / d log pi, row by row, then back through the policy.
    for critic in [&*c1, &*c2] {
        for (position, &r) in critic.min_rows.iter().enumerate() {
            let own = own(position, r);
            let gradient = &critic.d_action[own * act_dim..(own + 1) * act_dim];
            for (d, g) in actor.d_action[r * act_dim..(r + 1) * act_dim]
                .iter_mut()
                .zip(gradient)
            {
                *d = g * j_pi_factor;
            }
        }
    }
    // J_pi's entropy part as weighted as its -min Q part.
    actor.d_log_prob[..data_rows].fill(j_pi_factor * critic_weight * alpha / data_rows as f32);
    for (model, (start, n)) in [&*m1, &*m2].into_iter().zip(expert_halves) {
        for (d, g) in actor.d_action[start * act_dim..(start + n) * act_dim]
            .iter_mut()
            .zip(&model.d_action[..n * act_dim])
        {
            *d = g * expert_factor;
        }
        actor.d_log_prob[start..start + n].fill(0.0);
    }
    actor.backward(rows);

    let j_pi = (j_pi / data_rows as f64) as f32;
    let expert_mse = [mse_1, mse_2];
    let action_gradient = [pull[0] * j_pi_factor, pull[1] * expert_factor];
    let expert_total = match units.expert_pull {
        ExpertPull::Raw => eps * (mse_1 + mse_2) / 2.0,
        ExpertPull::Balanced | ExpertPull::AtLeast => expert_factor * (mse_1 + mse_2) / 2.0,
    };
    ActorLoss {
        total: j_pi_factor * critic_weight * j_pi + expert_total,
        j_pi,
        j_pi_scale,
        expert_mse,
        action_gradient,
        critic_agreement,
        log_pi_mean: (log_pi_sum / data_rows as f64) as f32,
        q_mean: (q_sum / data_rows as f64) as f32,
    }
}

/// MSE of one model on its half of the expert mini-batch, in `units`, each row's squared error
/// times its weight in `model.row_weight`, and d (eps/2 * MSE) / d action in `model.d_action`.
/// `model.target` holds the expert next states.
fn expert_state_matching(
    model: &mut ForwardModel,
    normalizer: &Normalizer,
    states: &[f32],
    actions: &[f32],
    eps: f32,
    units: ExpertErrorUnits,
) -> f32 {
    let obs_dim = normalizer.delta_mean.len();
    let act_dim = actions.len() / (states.len() / obs_dim);
    let in_dim = obs_dim + act_dim;
    let n = states.len() / obs_dim;
    for r in 0..n {
        normalizer.input(
            &states[r * obs_dim..(r + 1) * obs_dim],
            &actions[r * act_dim..(r + 1) * act_dim],
            &mut model.input[r * in_dim..(r + 1) * in_dim],
        );
    }
    model.net.forward(&model.input, model.acts.view(n));
    let out = model.acts.output(n);
    let mut sum_sq = 0.0f64;
    let coefficient = eps / 2.0 * 2.0 / n as f32;
    for r in 0..n {
        let weight = model.row_weight[r];
        let row_coefficient = coefficient * weight;
        for j in 0..obs_dim {
            let predicted = states[r * obs_dim + j]
                + normalizer.delta_mean[j]
                + normalizer.delta_std[j] * out[r * 2 * obs_dim + j];
            let raw_err = predicted - model.target[r * obs_dim + j];
            // d err / d out: the model's output is the delta in units of delta_std.
            let (err, d_err_d_out) = match units {
                ExpertErrorUnits::Raw => (raw_err, normalizer.delta_std[j]),
                ExpertErrorUnits::DeltaStd => (raw_err / normalizer.delta_std[j], 1.0),
            };
            sum_sq += (weight * err * err) as f64;
            model.d_out[r * 2 * obs_dim + j] = row_coefficient * err * d_err_d_out;
            model.d_out[r * 2 * obs_dim + obs_dim + j] = 0.0;
        }
    }
    model.net.backward(
        &model.input,
        model.acts.view(n),
        &model.d_out[..n * 2 * obs_dim],
        None,
        Some(InputGrad {
            first_column: obs_dim,
            out: &mut model.d_action[..n * act_dim],
        }),
    );
    for (d, std) in model.d_action[..n * act_dim]
        .iter_mut()
        .zip(normalizer.input_std[obs_dim..].iter().cycle())
    {
        *d /= std;
    }
    (sum_sq / n as f64) as f32
}

/// J(alpha) = mean(-alpha log pi - alpha H_bar) and its derivative with respect to log alpha.
pub fn alpha_loss_and_grad(log_alpha: f32, log_prob: &[f32], target_entropy: f32) -> (f32, f32) {
    let alpha = log_alpha.exp();
    let mean = log_prob
        .iter()
        .map(|&l| (-l - target_entropy) as f64)
        .sum::<f64>()
        / log_prob.len() as f64;
    let loss = alpha * mean as f32;
    (loss, loss)
}

/// Gaussian NLL of the normalized delta targets and its gradient in `model.grads`.
pub fn model_nll_and_grads(
    model: &mut ForwardModel,
    input: &[f32],
    target: &[f32],
    log_var: Bounded,
) -> f32 {
    let obs_dim = model.net.shape.output / 2;
    let rows = target.len() / obs_dim;
    model.net.forward(input, model.acts.view(rows));
    let nll = gaussian_nll(
        model.acts.output(rows),
        target,
        obs_dim,
        log_var,
        &mut model.d_out,
    );
    model.net.backward(
        input,
        model.acts.view(rows),
        &model.d_out[..rows * 2 * obs_dim],
        Some((&mut model.grads, false)),
        None,
    );
    nll
}

/// How the models are fitted at each trajectory start (Algorithm 1 line 3).
#[derive(Clone, Copy, Debug)]
struct ModelTraining {
    epochs: usize,
    batch_size: usize,
    log_var: Bounded,
    batches: ModelBatches,
}

/// Normalizes the transitions `indices` of D^m into `staging`: inputs [s, a] and the delta
/// targets in units of delta_std.
fn stage_model_batch(
    model_buffer: &ReplayBuffer,
    normalizer: &Normalizer,
    indices: &[usize],
    staging: &mut ModelStaging,
) {
    let (obs_dim, act_dim) = (model_buffer.obs_dim, model_buffer.act_dim);
    let in_dim = obs_dim + act_dim;
    for (row, &index) in indices.iter().enumerate() {
        model_buffer.copy_into(index, row, &mut staging.batch);
    }
    let batch = &staging.batch;
    for r in 0..indices.len() {
        normalizer.input(
            &batch.observations[r * obs_dim..(r + 1) * obs_dim],
            &batch.actions[r * act_dim..(r + 1) * act_dim],
            &mut staging.input[r * in_dim..(r + 1) * in_dim],
        );
        for j in 0..obs_dim {
            let delta =
                batch.next_observations[r * obs_dim + j] - batch.observations[r * obs_dim + j];
            staging.target[r * obs_dim + j] =
                (delta - normalizer.delta_mean[j]) / normalizer.delta_std[j];
        }
    }
}

/// Algorithm 1 line 3: `epochs` passes over D^m in mini-batches, both models on the same
/// shuffle (`ModelBatches::Shared`) or each on its own. Returns each model's mean NLL over the
/// last epoch.
fn train_models(
    models: &mut [ForwardModel; 2],
    normalizer: &Normalizer,
    model_buffer: &ReplayBuffer,
    work: &mut ModelWork,
    rng: &mut Rng,
    training: ModelTraining,
) -> [f32; 2] {
    let n = model_buffer.len;
    if n == 0 {
        return [f32::NAN; 2];
    }
    let independent = training.batches == ModelBatches::Independent;
    let in_dim = model_buffer.obs_dim + model_buffer.act_dim;
    let obs_dim = model_buffer.obs_dim;
    for order in [&mut work.order, &mut work.second_order] {
        order.clear();
        order.extend(0..n);
    }
    let mut last_epoch = [0.0f64; 2];
    for _ in 0..training.epochs {
        rng.shuffle(&mut work.order);
        if independent {
            rng.shuffle(&mut work.second_order);
        }
        last_epoch = [0.0; 2];
        let mut batches = 0;
        let chunks = work
            .order
            .chunks(training.batch_size)
            .zip(work.second_order.chunks(training.batch_size));
        for (chunk, second_chunk) in chunks {
            let rows = chunk.len();
            stage_model_batch(model_buffer, normalizer, chunk, &mut work.staging);
            if independent {
                stage_model_batch(model_buffer, normalizer, second_chunk, &mut work.second);
            }
            let first = &work.staging;
            let second = if independent { &work.second } else { first };
            let step = |m: &mut ForwardModel, staging: &ModelStaging| {
                let input = &staging.input[..rows * in_dim];
                let target = &staging.target[..rows * obs_dim];
                let nll = model_nll_and_grads(m, input, target, training.log_var);
                m.opt.apply(&mut m.net.params, &m.grads);
                nll
            };
            let [m1, m2] = &mut *models;
            let (nll_1, nll_2) = rayon::join(|| step(m1, first), || step(m2, second));
            last_epoch[0] += nll_1 as f64;
            last_epoch[1] += nll_2 as f64;
            batches += 1;
        }
        last_epoch = last_epoch.map(|s| s / batches as f64);
    }
    last_epoch.map(|s| s as f32)
}

/// Transitions of D^m whose disagreement is the reference d_ref of `Disagreement::Relative`.
pub const REFERENCE_TRANSITIONS: usize = 1024;
/// d_ref below this is taken as this (two models that agree exactly on their own data).
const MIN_REFERENCE_DISAGREEMENT: f32 = 1e-6;

/// What [`expert_trust`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
struct TrustSummary {
    /// The paper's delta_max (raw units), kept as a diagnostic.
    delta_max: f32,
    /// d_ref: the median normalized disagreement on a sample of D^m at its own actions.
    reference: f32,
    /// The median of the same over D^e at the policy's actions.
    expert_median: f32,
    /// The trust of that median state, w(median d) (eps_k of the scale-free rule).
    median_trust: f32,
}

/// `Disagreement::Relative`: each expert state's trust w(s) = 1 / (1 + (beta d(s) / d_ref)^p) into
/// `trust`, with d the RMS over state dimensions of the models' normalized mean difference (at
/// the policy's deterministic action on the expert states, at the recorded actions on D^m).
#[allow(clippy::too_many_arguments)]
fn expert_trust(
    actor: &mut Actor,
    models: &mut [ForwardModel; 2],
    normalizer: &Normalizer,
    expert: &ExpertSet,
    model_buffer: &ReplayBuffer,
    work: &mut ModelWork,
    rng: &mut Rng,
    beta: f32,
    exponent: f32,
    trust: &mut [f32],
) -> TrustSummary {
    let mut delta_max = 0.0f32;
    for_each_expert_prediction(actor, models, normalizer, expert, |row, _, outputs| {
        delta_max = delta_max.max(disagreement(normalizer, outputs));
        trust[row] = normalized_disagreement(outputs);
    });

    let obs_dim = model_buffer.obs_dim;
    let in_dim = obs_dim + model_buffer.act_dim;
    let reference = &mut work.reference;
    reference.clear();
    let chunk = work.staging.input.len() / in_dim;
    let samples = REFERENCE_TRANSITIONS.min(model_buffer.len);
    while reference.len() < samples {
        let rows = chunk.min(samples - reference.len());
        for index in &mut work.order[..rows] {
            *index = rng.below(model_buffer.len);
        }
        stage_model_batch(
            model_buffer,
            normalizer,
            &work.order[..rows],
            &mut work.staging,
        );
        let input = &work.staging.input[..rows * in_dim];
        let [m1, m2] = &mut *models;
        rayon::join(
            || m1.net.forward(input, m1.acts.view(rows)),
            || m2.net.forward(input, m2.acts.view(rows)),
        );
        let (out_1, out_2) = (m1.acts.output(rows), m2.acts.output(rows));
        for r in 0..rows {
            let row = r * 2 * obs_dim..(r + 1) * 2 * obs_dim;
            reference.push(normalized_disagreement([&out_1[row.clone()], &out_2[row]]));
        }
    }
    // Before the learner has data of its own (D^m empty) nothing tells how far the models can
    // be trusted: trust 0 (SAC) until it has.
    let d_ref = median(reference).map(|d| d.max(MIN_REFERENCE_DISAGREEMENT));
    let trust_of = |d: f32| match d_ref {
        Some(d_ref) => 1.0 / (1.0 + (beta * d / d_ref).powf(exponent)),
        None => 0.0,
    };

    reference.clear();
    reference.extend_from_slice(trust);
    let expert_median = median(reference).unwrap_or(f32::NAN);

    for w in trust.iter_mut() {
        *w = trust_of(*w);
    }
    TrustSummary {
        delta_max,
        reference: d_ref.unwrap_or(f32::NAN),
        expert_median,
        median_trust: trust_of(expert_median),
    }
}

/// The upper median (reorders `values`); `None` when empty.
fn median(values: &mut [f32]) -> Option<f32> {
    if values.is_empty() {
        return None;
    }
    let middle = values.len() / 2;
    Some(*values.select_nth_unstable_by(middle, f32::total_cmp).1)
}

/// RMS over state dimensions of the two models' mean outputs (normalized deltas, so in units
/// of each dimension's delta_std).
fn normalized_disagreement([out_1, out_2]: [&[f32]; 2]) -> f32 {
    let obs_dim = out_1.len() / 2;
    let sum_sq: f32 = out_1[..obs_dim]
        .iter()
        .zip(&out_2[..obs_dim])
        .map(|(a, b)| (a - b) * (a - b))
        .sum();
    (sum_sq / obs_dim as f32).sqrt()
}

/// Algorithm 1 line 4 over every expert state, with the policy's deterministic action.
fn delta_max(
    actor: &mut Actor,
    models: &mut [ForwardModel; 2],
    normalizer: &Normalizer,
    expert: &ExpertSet,
) -> f32 {
    let mut max = 0.0f32;
    for_each_expert_prediction(actor, models, normalizer, expert, |_, _, outputs| {
        max = max.max(disagreement(normalizer, outputs));
    });
    max
}

/// ||m_phi1 - m_phi2|| in raw units from the models' normalized delta outputs (mean first).
fn disagreement(normalizer: &Normalizer, [out_1, out_2]: [&[f32]; 2]) -> f32 {
    normalizer
        .delta_std
        .iter()
        .zip(out_1.iter().zip(out_2))
        .map(|(std, (a, b))| {
            let d = std * (a - b);
            d * d
        })
        .sum::<f32>()
        .sqrt()
}

/// Calls `visit(row, state, [out_1, out_2])` for every expert state with both models' outputs
/// (normalized delta mean, then log-variance) at the policy's deterministic action.
fn for_each_expert_prediction(
    actor: &mut Actor,
    models: &mut [ForwardModel; 2],
    normalizer: &Normalizer,
    expert: &ExpertSet,
    mut visit: impl FnMut(usize, &[f32], [&[f32]; 2]),
) {
    let obs_dim = actor.net.shape.input;
    let act_dim = actor.head.act_dim;
    let in_dim = obs_dim + act_dim;
    let chunk = (actor.input.len() / obs_dim).min(models[0].target.len() / obs_dim);
    for (chunk_index, states) in expert.states.chunks(chunk * obs_dim).enumerate() {
        let rows = states.len() / obs_dim;
        actor.input[..states.len()].copy_from_slice(states);
        forward_parallel(
            &actor.net,
            &actor.input[..states.len()],
            actor.acts.view(rows),
        );
        SquashedGaussian::mean_action(
            actor.acts.output(rows),
            act_dim,
            &mut actor.d_action[..rows * act_dim],
        );
        let actions = &actor.d_action[..rows * act_dim];
        let predict = |m: &mut ForwardModel| {
            for r in 0..rows {
                normalizer.input(
                    &states[r * obs_dim..(r + 1) * obs_dim],
                    &actions[r * act_dim..(r + 1) * act_dim],
                    &mut m.input[r * in_dim..(r + 1) * in_dim],
                );
            }
            m.net.forward(&m.input, m.acts.view(rows));
        };
        let [m1, m2] = models;
        rayon::join(|| predict(m1), || predict(m2));
        let (out_1, out_2) = (m1.acts.output(rows), m2.acts.output(rows));
        for r in 0..rows {
            let row = r * 2 * obs_dim..(r + 1) * 2 * obs_dim;
            visit(
                chunk_index * chunk + r,
                &states[r * obs_dim..(r + 1) * obs_dim],
                [&out_1[row.clone()], &out_2[row]],
            );
        }
    }
}

/// How the forward models fare on the expert states, with the policy's deterministic action:
/// what delta_max (Algorithm 1 line 4) is the maximum of, and how far each model's prediction
/// is from the expert's actual next state. Raw state units, one entry per expert state.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpertModelReport {
    /// ||m_phi1(s, pi(s)) - m_phi2(s, pi(s))||.
    pub disagreement: Vec<f32>,
    /// ||m_phi_i(s, pi(s)) - s'|| for both models, where s has a successor s' in its trajectory.
    pub model_error: Vec<Option<[f32; 2]>>,
    /// The state's step within its expert trajectory (0: the first state).
    pub step_in_trajectory: Vec<usize>,
}

impl SacEo {
    /// The models on the expert states now (a diagnostic: it allocates, unlike an update).
    pub fn expert_model_report(&mut self) -> ExpertModelReport {
        let obs_dim = self.obs_dim;
        let count = self.expert.state_count(obs_dim);
        let mut report = ExpertModelReport {
            disagreement: vec![0.0; count],
            model_error: vec![None; count],
            step_in_trajectory: vec![0; count],
        };
        for (index, &start) in self.expert.trajectory_starts.iter().enumerate() {
            let end = self
                .expert
                .trajectory_starts
                .get(index + 1)
                .copied()
                .unwrap_or(count);
            for row in start..end {
                report.step_in_trajectory[row] = row - start;
            }
        }
        let has_successor: std::collections::HashSet<usize> =
            self.expert.pairs.iter().copied().collect();
        let (states, normalizer) = (&self.expert.states, &self.normalizer);
        for_each_expert_prediction(
            &mut self.actor,
            &mut self.models,
            normalizer,
            &self.expert,
            |row, state, outputs| {
                report.disagreement[row] = disagreement(normalizer, outputs);
                if has_successor.contains(&row) {
                    let next = &states[(row + 1) * obs_dim..(row + 2) * obs_dim];
                    report.model_error[row] = Some(outputs.map(|out| {
                        (0..obs_dim)
                            .map(|j| {
                                let predicted = state[j]
                                    + normalizer.delta_mean[j]
                                    + normalizer.delta_std[j] * out[j];
                                (predicted - next[j]) * (predicted - next[j])
                            })
                            .sum::<f32>()
                            .sqrt()
                    }));
                }
            },
        );
        report
    }
}
