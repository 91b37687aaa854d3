"""One full SAC update in PyTorch, the workload of `bench_update` (see its --help).

Twin critics with targets, actor through both critics (min), temperature loss on a fresh sample
of the updated actor, Polyak averaging; 256-256 networks with LayerNorm+tanh after layer 1.
Prints one JSON line: {"median_ms": .., "p10_ms": .., "p90_ms": .., "times_ms": [..]}.
"""

import argparse
import json
import time

import numpy as np
import torch
from torch import nn

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


def mlp(inp: int, hidden: int, out: int) -> nn.Module:
    return nn.Sequential(
        nn.Linear(inp, hidden),
        nn.LayerNorm(hidden),
        nn.Tanh(),
        nn.Linear(hidden, hidden),
        nn.ReLU(),
        nn.Linear(hidden, out),
    )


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
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    obs_dim, act_dim, batch = args.obs, args.act, args.batch
    actor = mlp(obs_dim, args.hidden, 2 * act_dim)
    critics = [mlp(obs_dim + act_dim, args.hidden, 1) for _ in range(2)]
    targets = [mlp(obs_dim + act_dim, args.hidden, 1) for _ in range(2)]
    for t, c in zip(targets, critics):
        t.load_state_dict(c.state_dict())
        t.requires_grad_(False)
    critic_params = [p for c in critics for p in c.parameters()]
    target_params = [p for t in targets for p in t.parameters()]
    log_alpha = torch.tensor(np.log(0.1), dtype=torch.float32, requires_grad=True)
    critic_opt = torch.optim.Adam(critic_params, lr=3e-4)
    actor_opt = torch.optim.Adam(actor.parameters(), lr=1e-4)
    alpha_opt = torch.optim.Adam([log_alpha], lr=3e-4)
    target_entropy = -float(act_dim)
    gamma, tau = 0.99, 5e-3

    def sample(obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, raw = actor(obs).chunk(2, dim=-1)
        log_std = LOG_STD_MIN + (LOG_STD_MAX - LOG_STD_MIN) * torch.sigmoid(raw)
        u = mean + log_std.exp() * torch.randn_like(mean)
        a = torch.tanh(u)
        log_prob = (
            -0.5 * ((u - mean) / log_std.exp()) ** 2
            - log_std
            - 0.5 * np.log(2 * np.pi)
            - 2.0 * (np.log(2.0) - u - nn.functional.softplus(-2.0 * u))
        ).sum(-1)
        return a, log_prob

    def update(s, a, r, s2, d) -> None:
        alpha = log_alpha.exp().detach()
        with torch.no_grad():
            a2, logp2 = sample(s2)
            x2 = torch.cat([s2, a2], -1)
            q_next = torch.min(targets[0](x2), targets[1](x2)).squeeze(-1)
            y = r + gamma * (1 - d) * (q_next - alpha * logp2)
        x = torch.cat([s, a], -1)
        critic_loss = sum(0.5 * ((c(x).squeeze(-1) - y) ** 2).mean() for c in critics)
        critic_opt.zero_grad()
        critic_loss.backward()
        critic_opt.step()
        a_pi, logp = sample(s)
        x_pi = torch.cat([s, a_pi], -1)
        q_pi = torch.min(critics[0](x_pi), critics[1](x_pi)).squeeze(-1)
        actor_loss = (alpha * logp - q_pi).mean()
        actor_opt.zero_grad()
        actor_loss.backward()
        actor_opt.step()
        with torch.no_grad():
            _, logp_new = sample(s)
        alpha_loss = (-log_alpha.exp() * (logp_new + target_entropy)).mean()
        alpha_opt.zero_grad()
        alpha_loss.backward()
        alpha_opt.step()
        with torch.no_grad():
            torch._foreach_lerp_(target_params, critic_params, tau)

    gen = np.random.default_rng(0)
    s = torch.tensor(gen.standard_normal((batch, obs_dim)), dtype=torch.float32)
    a = torch.tensor(gen.uniform(-1, 1, (batch, act_dim)), dtype=torch.float32)
    r = torch.tensor(gen.standard_normal(batch), dtype=torch.float32)
    s2 = torch.tensor(gen.standard_normal((batch, obs_dim)), dtype=torch.float32)
    d = torch.zeros(batch)
    times = []
    for i in range(args.warmup + args.iters):
        start = time.perf_counter()
        update(s, a, r, s2, d)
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
