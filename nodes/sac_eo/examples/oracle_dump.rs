//! Writes identical weights, inputs and this engine's gradients of every loss (critic, actor
//! with the expert term in raw and in delta_std units, J_pi scaled by mean |Q|, and the
//! scale-free rule's trust-weighted, balanced expert term, temperature, model NLL) to a JSON
//! file,
//! for an independent implementation to recompute (tests/test_sac_eo_jax_oracle.py does it in
//! JAX).
//!
//! Usage: `cargo run -p sac_eo --example oracle_dump -- OUT.json`

use anyhow::{Context, Result};
use nn_engine::nn::{Bounded, Mlp};
use nn_engine::rng::Rng;
use sac_eo::algorithm::{
    actor_loss_and_grads, alpha_loss_and_grad, concat_rows, critic_loss_and_grads,
    model_nll_and_grads, soft_bellman_targets, LossUnits,
};
use sac_eo::buffer::Batch;
use sac_eo::parts::{Actor, Critic, ForwardModel, Normalizer};
use sac_eo::{CriticTrust, ExpertErrorUnits, ExpertPull, PolicyLossScale};
use serde_json::{json, Map, Value};

const OBS: usize = 5;
const ACT: usize = 3;
const HIDDEN: usize = 16;
const ROWS: usize = 8;
const EXPERT_ROWS: usize = 6;
/// The trust weights' scale in the AtLeast case at its floor (the JAX test applies the same).
const FLOOR_ROW_SCALE: f32 = 0.05;

fn random(rng: &mut Rng, len: usize, scale: f32) -> Vec<f32> {
    (0..len).map(|_| rng.symmetric(scale)).collect()
}

/// Perturbs the LayerNorm parameters so their gradients are not those of the identity.
fn perturbed(mut net: Mlp, rng: &mut Rng) -> Mlp {
    for (name, _, range) in net.shape.tensors() {
        if name.starts_with("ln_") {
            for p in &mut net.params[range] {
                *p += rng.symmetric(0.3);
            }
        }
    }
    net
}

fn tensors(net: &Mlp, flat: &[f32]) -> Value {
    let mut map = Map::new();
    for (name, shape, range) in net.shape.tensors() {
        map.insert(name.into(), json!({"shape": shape, "data": &flat[range]}));
    }
    Value::Object(map)
}

fn bounds(b: Bounded) -> Value {
    json!({"low": b.low, "high": b.high, "offset": b.offset})
}

fn main() -> Result<()> {
    let out = std::env::args()
        .nth(1)
        .context("usage: oracle_dump OUT.json")?;
    let mut rng = Rng::seed_from(2024);
    let log_std = Bounded::centred(-5.0, 2.0, 0.3f32.ln());
    let log_var = Bounded::centred(-10.0, 2.0, 0.0);
    let (alpha, gamma, eps, target_entropy) = (0.37f32, 0.99f32, 0.3f32, -(ACT as f32));

    let mut actor = Actor::new(
        OBS,
        ACT,
        HIDDEN,
        ROWS + EXPERT_ROWS,
        1e-4,
        log_std,
        &mut rng,
    );
    actor.net = perturbed(actor.net, &mut rng);
    let mut critics = [
        Critic::new(OBS, ACT, HIDDEN, ROWS, 3e-4, &mut rng),
        Critic::new(OBS, ACT, HIDDEN, ROWS, 3e-4, &mut rng),
    ];
    for critic in &mut critics {
        critic.net = perturbed(critic.net.clone(), &mut rng);
        critic.target = perturbed(critic.net.clone(), &mut rng);
        // Q values of a trained critic's size, so that J_pi's mean |Q| scale is not its floor.
        let (_, _, output_bias) = critic.net.shape.tensors().pop().expect("b3 comes last");
        critic.net.params[output_bias].fill(-12.0);
    }
    let mut models = [
        ForwardModel::new(OBS, ACT, HIDDEN, ROWS, 1e-3, &mut rng),
        ForwardModel::new(OBS, ACT, HIDDEN, ROWS, 1e-3, &mut rng),
    ];
    for model in &mut models {
        model.net = perturbed(model.net.clone(), &mut rng);
    }
    let normalizer = Normalizer {
        input_mean: random(&mut rng, OBS + ACT, 0.5),
        input_std: (0..OBS + ACT).map(|_| 0.5 + rng.uniform() as f32).collect(),
        delta_mean: random(&mut rng, OBS, 0.1),
        delta_std: (0..OBS).map(|_| 0.2 + rng.uniform() as f32).collect(),
    };

    let mut batch = Batch::new(OBS, ACT, ROWS);
    batch.observations = random(&mut rng, ROWS * OBS, 1.5);
    batch.actions = random(&mut rng, ROWS * ACT, 1.0);
    batch.rewards = random(&mut rng, ROWS, 1.0);
    batch.next_observations = random(&mut rng, ROWS * OBS, 1.5);
    batch.terminals = (0..ROWS)
        .map(|r| if r % 3 == 0 { 1.0 } else { 0.0 })
        .collect();
    let mut noise_next = vec![0.0; ROWS * ACT];
    rng.fill_normal(&mut noise_next);
    let mut noise_pi = vec![0.0; (ROWS + EXPERT_ROWS) * ACT];
    rng.fill_normal(&mut noise_pi);
    let mut noise_alpha = vec![0.0; ROWS * ACT];
    rng.fill_normal(&mut noise_alpha);
    let expert_states = random(&mut rng, EXPERT_ROWS * OBS, 1.5);
    let expert_next = random(&mut rng, EXPERT_ROWS * OBS, 1.5);

    // Critic: soft Bellman targets, then J_Q of critic 1.
    let mut scratch = vec![0.0; ROWS * (OBS + ACT)];
    let mut y = vec![0.0; ROWS];
    actor.noise[..ROWS * ACT].copy_from_slice(&noise_next);
    soft_bellman_targets(
        &mut actor,
        &mut critics,
        &batch,
        alpha,
        gamma,
        &mut scratch,
        &mut y,
    );
    let mut critic_input = vec![0.0; ROWS * (OBS + ACT)];
    concat_rows(
        &batch.observations,
        OBS,
        &batch.actions,
        ACT,
        &mut critic_input,
    );
    let critic_loss = critic_loss_and_grads(&mut critics[0], &critic_input, &y);

    // Actor: L_theta with the expert term, halves of the expert rows to model 1 and model 2.
    actor.input[..ROWS * OBS].copy_from_slice(&batch.observations);
    actor.input[ROWS * OBS..(ROWS + EXPERT_ROWS) * OBS].copy_from_slice(&expert_states);
    let half = EXPERT_ROWS / 2;
    models[0].target[..half * OBS].copy_from_slice(&expert_next[..half * OBS]);
    models[1].target[..(EXPERT_ROWS - half) * OBS].copy_from_slice(&expert_next[half * OBS..]);
    // Per-row trust of the scale-free rule's expert term (1 in the paper's).
    let row_weights: Vec<f32> = (0..EXPERT_ROWS).map(|_| 0.6 + rng.symmetric(0.4)).collect();
    // `row_scale`: the rows' trust weights times this (None: every row weighs 1).
    let mut actor_loss_in =
        |expert_error, policy_loss, expert_pull, row_scale: Option<f32>, critic_trust| {
            actor.noise[..noise_pi.len()].copy_from_slice(&noise_pi);
            for (k, &w) in row_weights.iter().enumerate() {
                let (model, row) = if k < half { (0, k) } else { (1, k - half) };
                models[model].row_weight[row] = row_scale.map_or(1.0, |scale| scale * w);
            }
            let loss = actor_loss_and_grads(
                &mut actor,
                &mut critics,
                &mut models,
                &normalizer,
                ROWS,
                EXPERT_ROWS,
                alpha,
                eps,
                LossUnits {
                    expert_error,
                    policy_loss,
                    expert_pull,
                    critic_trust,
                },
                &mut scratch,
            );
            (loss, tensors(&actor.net, &actor.grads))
        };
    let (actor_loss_free, actor_grads_free) = actor_loss_in(
        ExpertErrorUnits::DeltaStd,
        PolicyLossScale::Raw,
        ExpertPull::Balanced,
        Some(1.0),
        CriticTrust::Full,
    );
    // AtLeast on both sides of its floor: the expert term pulls more than J_pi over mean |Q|
    // here, less than raw J_pi when its rows weigh a twentieth.
    let (actor_loss_at_least, actor_grads_at_least) = actor_loss_in(
        ExpertErrorUnits::DeltaStd,
        PolicyLossScale::MeanAbsQ,
        ExpertPull::AtLeast,
        Some(1.0),
        CriticTrust::Full,
    );
    let (actor_loss_floor, actor_grads_floor) = actor_loss_in(
        ExpertErrorUnits::DeltaStd,
        PolicyLossScale::Raw,
        ExpertPull::AtLeast,
        Some(FLOOR_ROW_SCALE),
        CriticTrust::Full,
    );
    // critic_trust: agreement, J_pi weighted by its critics' agreement.
    let (actor_loss_trust, actor_grads_trust) = actor_loss_in(
        ExpertErrorUnits::DeltaStd,
        PolicyLossScale::MeanAbsQ,
        ExpertPull::AtLeast,
        Some(1.0),
        CriticTrust::Agreement,
    );
    let (actor_loss_scaled, actor_grads_scaled) = actor_loss_in(
        ExpertErrorUnits::DeltaStd,
        PolicyLossScale::MeanAbsQ,
        ExpertPull::Raw,
        None,
        CriticTrust::Full,
    );
    let (actor_loss_delta_std, actor_grads_delta_std) = actor_loss_in(
        ExpertErrorUnits::DeltaStd,
        PolicyLossScale::Raw,
        ExpertPull::Raw,
        None,
        CriticTrust::Full,
    );
    let (actor_loss, actor_grads) = actor_loss_in(
        ExpertErrorUnits::Raw,
        PolicyLossScale::Raw,
        ExpertPull::Raw,
        None,
        CriticTrust::Full,
    );

    // Temperature: J(alpha) on a fresh sample.
    actor.input[..ROWS * OBS].copy_from_slice(&batch.observations);
    actor.noise[..ROWS * ACT].copy_from_slice(&noise_alpha);
    actor.sample(ROWS);
    let (alpha_loss, d_log_alpha) =
        alpha_loss_and_grad(alpha.ln(), &actor.head.log_prob[..ROWS], target_entropy);

    // Model NLL on a normalized mini-batch.
    let model_input = random(&mut rng, ROWS * (OBS + ACT), 1.5);
    let model_target = random(&mut rng, ROWS * OBS, 1.5);
    let model_nll = model_nll_and_grads(&mut models[0], &model_input, &model_target, log_var);

    let losses = json!({
        "critic1": critic_loss, "actor": actor_loss.total, "j_pi": actor_loss.j_pi,
        "expert_mse": actor_loss.expert_mse, "alpha": alpha_loss, "model1_nll": model_nll,
        "action_gradient": actor_loss.action_gradient,
        "action_gradient_delta_std": actor_loss_delta_std.action_gradient,
        "action_gradient_scaled": actor_loss_scaled.action_gradient,
        "actor_delta_std": actor_loss_delta_std.total,
        "expert_mse_delta_std": actor_loss_delta_std.expert_mse,
        "actor_scaled": actor_loss_scaled.total,
        "expert_mse_scaled": actor_loss_scaled.expert_mse,
        "j_pi_scale": actor_loss_scaled.j_pi_scale,
        "actor_scale_free": actor_loss_free.total,
        "expert_mse_scale_free": actor_loss_free.expert_mse,
        "action_gradient_scale_free": actor_loss_free.action_gradient,
        "actor_at_least": actor_loss_at_least.total,
        "expert_mse_at_least": actor_loss_at_least.expert_mse,
        "action_gradient_at_least": actor_loss_at_least.action_gradient,
        "actor_at_least_floor": actor_loss_floor.total,
        "expert_mse_at_least_floor": actor_loss_floor.expert_mse,
        "action_gradient_at_least_floor": actor_loss_floor.action_gradient,
        "floor_row_scale": FLOOR_ROW_SCALE,
        "actor_critic_trust": actor_loss_trust.total,
        "expert_mse_critic_trust": actor_loss_trust.expert_mse,
        "action_gradient_critic_trust": actor_loss_trust.action_gradient,
        "critic_agreement": actor_loss_trust.critic_agreement,
    });
    let dump = json!({
        "obs_dim": OBS, "act_dim": ACT, "rows": ROWS, "expert_rows": EXPERT_ROWS,
        "alpha": alpha, "gamma": gamma, "eps": eps, "target_entropy": target_entropy,
        "log_std": bounds(log_std), "log_var": bounds(log_var),
        "actor": tensors(&actor.net, &actor.net.params),
        "critic1": tensors(&critics[0].net, &critics[0].net.params),
        "critic2": tensors(&critics[1].net, &critics[1].net.params),
        "critic1_target": tensors(&critics[0].target, &critics[0].target.params),
        "critic2_target": tensors(&critics[1].target, &critics[1].target.params),
        "model1": tensors(&models[0].net, &models[0].net.params),
        "model2": tensors(&models[1].net, &models[1].net.params),
        "normalizer": normalizer,
        "batch": {
            "observations": batch.observations, "actions": batch.actions, "rewards": batch.rewards,
            "next_observations": batch.next_observations, "terminals": batch.terminals,
        },
        "noise_next": noise_next, "noise_pi": noise_pi, "noise_alpha": noise_alpha,
        "expert_states": expert_states, "expert_next": expert_next, "row_weights": row_weights,
        "model_input": model_input, "model_target": model_target,
        "bellman_target": y,
        "losses": losses,
        "grads": {
            "critic1": tensors(&critics[0].net, &critics[0].grads),
            "actor": actor_grads,
            "actor_delta_std": actor_grads_delta_std,
            "actor_scaled": actor_grads_scaled,
            "actor_scale_free": actor_grads_free,
            "actor_at_least": actor_grads_at_least,
            "actor_at_least_floor": actor_grads_floor,
            "actor_critic_trust": actor_grads_trust,
            "log_alpha": d_log_alpha,
            "model1": tensors(&models[0].net, &models[0].grads),
        },
    });
    std::fs::write(&out, serde_json::to_string(&dump)?)
        .with_context(|| format!("writing {out}"))?;
    Ok(())
}
