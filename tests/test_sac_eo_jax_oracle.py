"""The sac_eo crate's gradients of every loss against an independent JAX implementation.

The Rust example `oracle_dump` writes weights, inputs, losses and gradients; JAX (float64)
recomputes them from the same weights and inputs. Relative error per tensor < 1e-3.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "nodes" / "sac_eo" / "bench"))
from sac_eo_jax import bounded, mlp, squashed_sample

TOLERANCE = 1e-3


@pytest.fixture(scope="module")
def dump(tmp_path_factory):
    out = tmp_path_factory.mktemp("oracle") / "dump.json"
    subprocess.run(
        [
            "cargo",
            "run",
            "--quiet",
            "-p",
            "sac_eo",
            "--example",
            "oracle_dump",
            "--",
            str(out),
        ],
        cwd=REPO,
        check=True,
        env=os.environ,
    )
    return json.loads(out.read_text())


def params(d, name):
    return {
        k: jnp.asarray(v["data"], jnp.float64).reshape(v["shape"])
        for k, v in d[name].items()
    }


def arr(d, name, cols=None):
    a = jnp.asarray(d[name], jnp.float64)
    return a if cols is None else a.reshape(-1, cols)


def rel_err(got, expected):
    got, expected = np.asarray(got, np.float64), np.asarray(expected, np.float64)
    return np.linalg.norm(got - expected) / max(np.linalg.norm(expected), 1e-12)


def assert_close(name, got, expected):
    for k in expected:
        g = (
            np.asarray(got[k]["data"]).reshape(got[k]["shape"])
            if isinstance(got[k], dict)
            else got[k]
        )
        err = rel_err(g, expected[k])
        assert err < TOLERANCE, f"{name}.{k}: relative error {err:.2e}"


def actor_sample(d, actor, s, noise):
    b = d["log_std"]
    return squashed_sample(actor, s, noise, b["low"], b["high"], b["offset"])


def q_min(c1, c2, s, a):
    x = jnp.concatenate([s, a], -1)
    return jnp.minimum(mlp(c1, x), mlp(c2, x))[:, 0]


def bellman_target(d):
    o, a = d["obs_dim"], d["act_dim"]
    batch = d["batch"]
    s2 = arr(batch, "next_observations", o)
    a2, logp2 = actor_sample(d, params(d, "actor"), s2, arr(d, "noise_next", a))
    q = q_min(params(d, "critic1_target"), params(d, "critic2_target"), s2, a2)
    r, term = arr(batch, "rewards"), arr(batch, "terminals")
    return r + d["gamma"] * (1 - term) * (q - d["alpha"] * logp2)


def test_soft_bellman_target_and_critic_gradient(dump):
    d = dump
    o, a = d["obs_dim"], d["act_dim"]
    y = bellman_target(d)
    assert rel_err(d["bellman_target"], y) < TOLERANCE
    batch = d["batch"]
    x = jnp.concatenate([arr(batch, "observations", o), arr(batch, "actions", a)], -1)

    def loss(c):
        return jnp.mean(0.5 * (mlp(c, x)[:, 0] - y) ** 2)

    value, grads = jax.value_and_grad(loss)(params(d, "critic1"))
    assert rel_err(d["losses"]["critic1"], value) < TOLERANCE
    assert_close("critic1", d["grads"]["critic1"], grads)


@pytest.mark.parametrize(
    ("units", "policy_loss_scale", "pull", "suffix"),
    [
        ("raw", "raw", "raw", ""),
        ("delta_std", "raw", "raw", "_delta_std"),
        ("delta_std", "mean_abs_q", "raw", "_scaled"),
        # Trust-weighted rows, the expert term rescaled to a share of the pull.
        ("delta_std", "raw", "balanced", "_scale_free"),
        # The scale-free rule: that share as a floor, above it (mean |Q|) and at it (raw J_pi).
        ("delta_std", "mean_abs_q", "at_least", "_at_least"),
        ("delta_std", "raw", "at_least", "_at_least_floor"),
        # ... and J_pi weighted by its critics' agreement (the default's full actor loss).
        ("delta_std", "mean_abs_q", "at_least", "_critic_trust"),
    ],
)
def test_actor_gradient_with_expert_term(dump, units, policy_loss_scale, pull, suffix):
    d = dump
    o, a, rows, n_e = d["obs_dim"], d["act_dim"], d["rows"], d["expert_rows"]
    alpha, eps = d["alpha"], d["eps"]
    norm = {k: jnp.asarray(v, jnp.float64) for k, v in d["normalizer"].items()}
    s = arr(d["batch"], "observations", o)
    s_e, s_e_next = arr(d, "expert_states", o), arr(d, "expert_next", o)
    noise = arr(d, "noise_pi", a)
    c1, c2 = params(d, "critic1"), params(d, "critic2")
    models = (params(d, "model1"), params(d, "model2"))
    half = n_e // 2
    # delta_std units: each dimension's error divided by the models' std of its one-step change.
    error_scale = norm["delta_std"] if units == "delta_std" else 1.0
    weights = jnp.asarray(d["row_weights"], jnp.float64)
    if pull == "raw":
        weights = jnp.ones_like(weights)
    if suffix == "_at_least_floor":
        # Lighter rows, so that the expert term pulls less than J_pi and the floor applies.
        weights = weights * d["losses"]["floor_row_scale"]
    w_1, w_2 = weights[:half], weights[half:]

    def mse(model, states, next_states, actions, row_weights):
        x = (jnp.concatenate([states, actions], -1) - norm["input_mean"]) / norm[
            "input_std"
        ]
        predicted = (
            states + norm["delta_mean"] + norm["delta_std"] * mlp(model, x)[:, :o]
        )
        errors = (predicted - next_states) / error_scale
        return jnp.sum(row_weights[:, None] * errors**2) / states.shape[0]

    def expert_mean(e):
        mse_1 = mse(models[0], s_e[:half], s_e_next[:half], e[:half], w_1)
        return (mse_1 + mse(models[1], s_e[half:], s_e_next[half:], e[half:], w_2)) / 2

    def pulls(actions, j_pi_scale):
        """Each term's pull at weight 1: the sum over rows of ||d term / d a||."""

        def q_term(data_actions):
            return -jnp.mean(q_min(c1, c2, s, data_actions)) / j_pi_scale

        return (
            jnp.sum(jnp.linalg.norm(jax.grad(q_term)(actions[:rows]), axis=1)),
            jnp.sum(jnp.linalg.norm(jax.grad(expert_mean)(actions[rows:]), axis=1)),
        )

    def critic_agreement(data_actions):
        """The cosine of the two critics' action gradients over the batch, at least 0."""
        g1, g2 = (
            jax.grad(lambda x, c=c: jnp.sum(mlp(c, jnp.concatenate([s, x], -1))))(
                data_actions
            )
            for c in (c1, c2)
        )
        cosine = jnp.sum(g1 * g2) / (jnp.linalg.norm(g1) * jnp.linalg.norm(g2))
        return jnp.maximum(cosine, 0.0)

    def loss(actor):
        actions, logp = actor_sample(d, actor, jnp.concatenate([s, s_e]), noise)
        q = q_min(c1, c2, s, actions[:rows])
        j_pi = jnp.mean(alpha * logp[:rows] - q)
        # mean_abs_q: J_pi over mean |min Q| (at least 1), a constant of the step.
        j_pi_scale = jax.lax.stop_gradient(jnp.maximum(jnp.mean(jnp.abs(q)), 1.0))
        if policy_loss_scale == "raw":
            j_pi_scale = 1.0
        e = actions[rows:]
        mse_1 = mse(models[0], s_e[:half], s_e_next[:half], e[:half], w_1)
        mse_2 = mse(models[1], s_e[half:], s_e_next[half:], e[half:], w_2)
        expert_weight = eps
        j_pi_weight = 1 - eps
        if pull != "raw":
            # Constants of the step: each term over its own pull (balanced), or the expert
            # term at eps times the ratio of J_pi's pull to its own where that is above 1
            # (at_least).
            pull_q, pull_e = pulls(jax.lax.stop_gradient(actions), j_pi_scale)
            if pull == "balanced":
                j_pi_weight = jax.lax.stop_gradient((1 - eps) / pull_q)
                expert_weight = jax.lax.stop_gradient(eps / pull_e)
            else:
                ratio = jnp.maximum(pull_q / pull_e, 1.0)
                expert_weight = jax.lax.stop_gradient(eps * ratio)
        trust = 1.0
        if suffix == "_critic_trust":
            trust = jax.lax.stop_gradient(critic_agreement(actions[:rows]))
        j_pi_term = trust * j_pi_weight * j_pi / j_pi_scale
        return j_pi_term + expert_weight * (mse_1 + mse_2) / 2, (
            j_pi,
            mse_1,
            mse_2,
            j_pi_scale,
            expert_weight,
            trust * j_pi_weight,
        )

    (value, (j_pi, mse_1, mse_2, j_pi_scale, expert_weight, j_pi_weight)), grads = (
        jax.value_and_grad(loss, has_aux=True)(params(d, "actor"))
    )
    losses = d["losses"]
    if policy_loss_scale == "mean_abs_q":
        # The scale must be well above its floor here, or this case would not test it.
        assert j_pi_scale > 5.0
        assert rel_err(losses["j_pi_scale"], j_pi_scale) < TOLERANCE
    assert rel_err(losses["actor" + suffix], value) < TOLERANCE
    assert rel_err(losses["j_pi"], j_pi) < TOLERANCE
    assert rel_err(losses["expert_mse" + suffix], [mse_1, mse_2]) < TOLERANCE
    assert_close("actor" + suffix, d["grads"]["actor" + suffix], grads)

    # Each term's pull on the sampled actions as weighted in L_theta.
    actions, _ = actor_sample(d, params(d, "actor"), jnp.concatenate([s, s_e]), noise)
    pull_q, pull_e = pulls(actions, j_pi_scale)
    pull_weighted = [j_pi_weight * pull_q, expert_weight * pull_e]
    assert rel_err(losses["action_gradient" + suffix], pull_weighted) < TOLERANCE
    share = pull_weighted[1] / (pull_weighted[0] + pull_weighted[1])
    if pull == "balanced" or suffix == "_at_least_floor":
        # eps is the expert term's share of the pull, whatever the units.
        assert rel_err(pull_weighted[1] / pull_weighted[0], eps / (1 - eps)) < TOLERANCE
    if pull == "balanced":
        # ... and the total pull is 1.
        assert rel_err(pull_weighted[0] + pull_weighted[1], 1.0) < TOLERANCE
    if pull == "at_least":
        # Each case must be on its side of the floor, or it would not test that side.
        assert (pull_e > pull_q) == (suffix != "_at_least_floor")
        assert share >= eps * (1 - TOLERANCE)
    if suffix == "_critic_trust":
        # The agreement must be strictly between its bounds here, or this would not test it.
        trust = j_pi_weight / (1 - eps)
        assert 0.05 < trust < 0.95
        assert rel_err(losses["critic_agreement"], trust) < TOLERANCE
    if pull != "raw":
        # The weights must matter here, or this case would not test them.
        assert rel_err(losses["expert_mse_delta_std"], [mse_1, mse_2]) > 0.05
    if units == "delta_std":
        # The two units must differ here, or this case would not test the scaling.
        assert rel_err(losses["expert_mse"], [mse_1, mse_2]) > 0.1


def test_temperature_gradient(dump):
    d = dump
    o, a = d["obs_dim"], d["act_dim"]
    _, logp = actor_sample(
        d,
        params(d, "actor"),
        arr(d["batch"], "observations", o),
        arr(d, "noise_alpha", a),
    )

    def loss(log_alpha):
        return jnp.mean(
            -jnp.exp(log_alpha) * logp - jnp.exp(log_alpha) * d["target_entropy"]
        )

    value, grad = jax.value_and_grad(loss)(jnp.log(d["alpha"]))
    assert rel_err(d["losses"]["alpha"], value) < TOLERANCE
    assert rel_err(d["grads"]["log_alpha"], grad) < TOLERANCE


def test_model_nll_gradient(dump):
    d = dump
    o, a = d["obs_dim"], d["act_dim"]
    x, target = arr(d, "model_input", o + a), arr(d, "model_target", o)
    b = d["log_var"]

    def loss(model):
        out = mlp(model, x)
        mean, log_var = (
            out[:, :o],
            bounded(out[:, o:], b["low"], b["high"], b["offset"]),
        )
        per_dim = 0.5 * (
            (target - mean) ** 2 * jnp.exp(-log_var) + log_var + jnp.log(2 * jnp.pi)
        )
        return jnp.mean(jnp.sum(per_dim, -1))

    value, grads = jax.value_and_grad(loss)(params(d, "model1"))
    assert rel_err(d["losses"]["model1_nll"], value) < TOLERANCE
    assert_close("model1", d["grads"]["model1"], grads)
