"""How well a run's reward model (`sac.expert_replay_fraction`) labels expert transitions.

Mean r_hat over D^e's pairs (at the trust actor's mean actions) against the expert's mean reward
per step (its return over its steps), and the model's fit on a sample of D. Reads the
checkpoint's safetensors by hand (8-byte header length, JSON header, little-endian f32).

    python reward_check.py RUN_DIR/learner/checkpoint EXPERT_REWARD_PER_STEP
"""

import json
import struct
import sys
from pathlib import Path

import numpy as np


def load(path):
    raw = Path(path).read_bytes()
    n = struct.unpack("<Q", raw[:8])[0]
    header = json.loads(raw[8 : 8 + n])
    out = {}
    for name, meta in header.items():
        if name == "__metadata__":
            continue
        a, b = meta["data_offsets"]
        out[name] = (
            np.frombuffer(raw[8 + n + a : 8 + n + b], dtype=np.float32)
            .reshape(meta["shape"])
            .astype(np.float64)
        )
    return out


def mlp(w, prefix, x):
    p = lambda k: w[f"{prefix}.{k}"]
    z = x @ p("w1") + p("b1")
    z = (z - z.mean(-1, keepdims=True)) / np.sqrt(z.var(-1, keepdims=True) + 1e-5) * p(
        "ln_gain"
    ) + p("ln_bias")
    h = np.maximum(np.tanh(z) @ p("w2") + p("b2"), 0)
    return h @ p("w3") + p("b3")


def main() -> None:
    ckpt, expert_mean_reward = sys.argv[1], float(sys.argv[2])
    w = load(f"{ckpt}/weights.safetensors")
    state = json.loads(Path(f"{ckpt}/state.json").read_text())
    states = w["expert.states"]
    pairs = np.array(state["expert_pairs"])
    act_dim = w["actor.w3"].shape[1] // 2
    s, s_next = states[pairs], states[pairs + 1]
    a_hat = np.tanh(mlp(w, "actor", s)[:, :act_dim])
    r_hat = mlp(w, "reward_model", np.concatenate([s_next, a_hat], 1))[:, 0]
    replay = load(f"{ckpt}/replay.safetensors")
    idx = np.random.default_rng(0).choice(
        len(replay["replay.rewards"]), 5000, replace=False
    )
    r = replay["replay.rewards"][idx]
    pred = mlp(
        w,
        "reward_model",
        np.concatenate(
            [replay["replay.next_observations"][idx], replay["replay.actions"][idx]], 1
        ),
    )[:, 0]
    print(
        f"{ckpt}: r_hat on D^e mean {r_hat.mean():.3f} (expert per step {expert_mean_reward:.3f}), "
        f"quantiles 10/50/90 {np.percentile(r_hat, [10, 50, 90]).round(3)}; on D: rmse {np.sqrt(((pred - r) ** 2).mean()):.4f}, "
        f"reward std {r.std():.3f}, mean {r.mean():.3f}"
    )


if __name__ == "__main__":
    main()
