"""The SAC-EO networks and losses written independently in JAX: the benchmark's JAX side and
the gradient oracle of tests/test_sac_eo_jax_oracle.py. Parameter layout as in the Rust crate:
weights [fan_in, fan_out], so a layer is x @ W + b."""

import jax
import jax.numpy as jnp

LAYER_NORM_EPS = 1e-5
HALF_LN_TAU = 0.5 * jnp.log(2.0 * jnp.pi)


def init_mlp(key, inp, hidden, out):
    k = jax.random.split(key, 6)

    def uniform(key, shape, fan_in):
        bound = 1.0 / jnp.sqrt(fan_in)
        return jax.random.uniform(key, shape, jnp.float32, -bound, bound)

    return {
        "w1": uniform(k[0], (inp, hidden), inp),
        "b1": uniform(k[1], (hidden,), inp),
        "ln_gain": jnp.ones(hidden, jnp.float32),
        "ln_bias": jnp.zeros(hidden, jnp.float32),
        "w2": uniform(k[2], (hidden, hidden), hidden),
        "b2": uniform(k[3], (hidden,), hidden),
        "w3": uniform(k[4], (hidden, out), hidden),
        "b3": uniform(k[5], (out,), hidden),
    }


def mlp(p, x):
    z = x @ p["w1"] + p["b1"]
    mean = z.mean(-1, keepdims=True)
    var = ((z - mean) ** 2).mean(-1, keepdims=True)
    h = jnp.tanh(
        (z - mean) / jnp.sqrt(var + LAYER_NORM_EPS) * p["ln_gain"] + p["ln_bias"]
    )
    h = jax.nn.relu(h @ p["w2"] + p["b2"])
    return h @ p["w3"] + p["b3"]


def bounded(raw, low, high, offset):
    return low + (high - low) * jax.nn.sigmoid(raw + offset)


def squashed_sample(actor, s, noise, low=-5.0, high=2.0, offset=0.0):
    """a = tanh(mean + std * noise) and log pi(a|s) with the tanh correction."""
    out = mlp(actor, s)
    act_dim = noise.shape[-1]
    mean, raw = out[:, :act_dim], out[:, act_dim:]
    log_std = bounded(raw, low, high, offset)
    u = mean + jnp.exp(log_std) * noise
    log_det = 2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u))
    log_prob = jnp.sum(-0.5 * noise**2 - log_std - HALF_LN_TAU - log_det, -1)
    return jnp.tanh(u), log_prob


def adam_init(params):
    zeros = jax.tree_util.tree_map(jnp.zeros_like, params)
    return {"m": zeros, "v": zeros, "t": jnp.int32(0)}


def adam_update(params, grads, opt, lr, b1=0.9, b2=0.999, eps=1e-8):
    t = opt["t"] + 1
    m = jax.tree_util.tree_map(lambda m, g: b1 * m + (1 - b1) * g, opt["m"], grads)
    v = jax.tree_util.tree_map(lambda v, g: b2 * v + (1 - b2) * g * g, opt["v"], grads)
    step = lr / (1 - b1**t)
    correction = 1 / (1 - b2**t)
    new = jax.tree_util.tree_map(
        lambda p, m, v: p - step * m / (jnp.sqrt(v * correction) + eps), params, m, v
    )
    return new, {"m": m, "v": v, "t": t}
