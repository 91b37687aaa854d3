"""One full SAC update in JAX (jit, CPU), the workload of `bench_update` (see its --help).

The same update as torch_update.py: twin critics with targets, actor through both critics
(min), temperature loss on a fresh sample of the updated actor, Polyak averaging; 256-256
networks with LayerNorm+tanh after layer 1; Adam written out (optax is not a dependency).
Prints one JSON line: {"median_ms": .., "p10_ms": .., "p90_ms": .., "times_ms": [..]}.
"""

import argparse
import json
import os
import time


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--obs", type=int, default=24)
    parser.add_argument("--act", type=int, default=6)
    parser.add_argument("--hidden", type=int, default=256)
    parser.add_argument("--iters", type=int, default=150)
    parser.add_argument("--warmup", type=int, default=20)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "")
        + f" --xla_cpu_multi_thread_eigen=true intra_op_parallelism_threads={args.threads}"
    )
    import jax
    import jax.numpy as jnp
    import numpy as np
    from sac_eo_jax import adam_init, adam_update, init_mlp, mlp, squashed_sample

    obs_dim, act_dim, batch, hidden = args.obs, args.act, args.batch, args.hidden
    gamma, tau, target_entropy = 0.99, 5e-3, -float(act_dim)
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    actor = init_mlp(keys[0], obs_dim, hidden, 2 * act_dim)
    critics = (
        init_mlp(keys[1], obs_dim + act_dim, hidden, 1),
        init_mlp(keys[2], obs_dim + act_dim, hidden, 1),
    )
    state = {
        "actor": actor,
        "critics": critics,
        "targets": critics,
        "log_alpha": jnp.log(jnp.float32(0.1)),
        "actor_opt": adam_init(actor),
        "critic_opt": adam_init(critics),
        "alpha_opt": adam_init(jnp.float32(0.0)),
        "key": keys[3],
    }

    def q_min(critic_params, s, a):
        x = jnp.concatenate([s, a], -1)
        return jnp.minimum(mlp(critic_params[0], x), mlp(critic_params[1], x))[:, 0]

    @jax.jit
    def update(st, s, a, r, s2, d):
        key, k_next, k_pi, k_alpha = jax.random.split(st["key"], 4)
        alpha = jnp.exp(st["log_alpha"])
        a2, logp2 = squashed_sample(
            st["actor"], s2, jax.random.normal(k_next, (s2.shape[0], act_dim))
        )
        y = r + gamma * (1 - d) * (q_min(st["targets"], s2, a2) - alpha * logp2)
        y = jax.lax.stop_gradient(y)

        def critic_loss(cp):
            x = jnp.concatenate([s, a], -1)
            return sum(0.5 * jnp.mean((mlp(c, x)[:, 0] - y) ** 2) for c in cp)

        critic_grads = jax.grad(critic_loss)(st["critics"])
        critics, critic_opt = adam_update(
            st["critics"], critic_grads, st["critic_opt"], 3e-4
        )
        noise_pi = jax.random.normal(k_pi, (s.shape[0], act_dim))

        def actor_loss(ap):
            a_pi, logp = squashed_sample(ap, s, noise_pi)
            return jnp.mean(alpha * logp - q_min(critics, s, a_pi))

        actor_grads = jax.grad(actor_loss)(st["actor"])
        actor, actor_opt = adam_update(st["actor"], actor_grads, st["actor_opt"], 1e-4)
        _, logp_new = squashed_sample(
            actor, s, jax.random.normal(k_alpha, (s.shape[0], act_dim))
        )
        logp_new = jax.lax.stop_gradient(logp_new)
        alpha_grad = jax.grad(
            lambda la: jnp.mean(-jnp.exp(la) * (logp_new + target_entropy))
        )(st["log_alpha"])
        log_alpha, alpha_opt = adam_update(
            st["log_alpha"], alpha_grad, st["alpha_opt"], 3e-4
        )
        targets = jax.tree_util.tree_map(
            lambda t, c: tau * c + (1 - tau) * t, st["targets"], critics
        )
        return {
            "actor": actor,
            "critics": critics,
            "targets": targets,
            "log_alpha": log_alpha,
            "actor_opt": actor_opt,
            "critic_opt": critic_opt,
            "alpha_opt": alpha_opt,
            "key": key,
        }

    gen = np.random.default_rng(0)
    s = jnp.asarray(gen.standard_normal((batch, obs_dim)), jnp.float32)
    a = jnp.asarray(gen.uniform(-1, 1, (batch, act_dim)), jnp.float32)
    r = jnp.asarray(gen.standard_normal(batch), jnp.float32)
    s2 = jnp.asarray(gen.standard_normal((batch, obs_dim)), jnp.float32)
    d = jnp.zeros(batch, jnp.float32)
    times = []
    for i in range(args.warmup + args.iters):
        start = time.perf_counter()
        state = update(state, s, a, r, s2, d)
        jax.block_until_ready(state)
        if i >= args.warmup:
            times.append((time.perf_counter() - start) * 1e3)
    print(
        json.dumps(
            {
                "median_ms": float(np.median(times)),
                "p10_ms": float(np.percentile(times, 10)),
                "p90_ms": float(np.percentile(times, 90)),
                "times_ms": times,
            }
        )
    )


if __name__ == "__main__":
    main()
