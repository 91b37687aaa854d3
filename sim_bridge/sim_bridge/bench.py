"""Throughput: env-steps/s over DDS against a trivial responder, and raw dm_control stepping.

The responder runs in its own process (``python -m sim_bridge responder``); the bridge runs in
this one. Raw stepping uses the same tasks, seeds and action formula, in this process, right after
the DDS measurement, so both numbers come from the same run on the same machine.
"""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

from .bridge import Bridge, BridgeConfig
from .envs import TASKS, Env
from .responder import probe_action
from .transport import DdsSettings, open_transport


def add_bench_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", nargs="+", choices=TASKS, default=["point_mass-easy"])
    parser.add_argument("--num-envs", nargs="+", type=int, default=[4])
    parser.add_argument("--seconds", type=float, default=10.0, help="measured time per mode and case")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="end with one JSON line of the results")


def measure_raw(task: str, num_envs: int, seed: int, seconds: float) -> float:
    envs = [Env(task, seed + env_id) for env_id in range(num_envs)]
    low, high = envs[0].spec.action_low, envs[0].spec.action_high
    for env in envs:
        env.reset()
    steps = 0
    deadline = time.perf_counter() + seconds
    start = time.perf_counter()
    while time.perf_counter() < deadline:
        for env_id, env in enumerate(envs):
            action = env.clip(probe_action(low, high, env_id, env.steps))
            result = env.step(action)
            if result.terminal or result.truncated:
                env.reset()
            steps += 1
    return steps / (time.perf_counter() - start)


def measure_dds(task: str, num_envs: int, seed: int, seconds: float, settings: DdsSettings, backend: str):
    responder_cmd = [
        sys.executable,
        "-m",
        "sim_bridge",
        "responder",
        "--log-level",
        "WARNING",
        "--transport",
        backend,
        "--domain-id",
        str(settings.domain_id),
        "--interface",
        settings.interface,
        *[arg for peer in settings.peers or () for arg in ("--peer", peer)],
        *(["--multicast"] if settings.multicast else []),
    ]
    env = dict(os.environ)
    package_root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [package_root, env.get("PYTHONPATH")]))
    responder = subprocess.Popen(responder_cmd, env=env)
    try:
        with open_transport(backend, settings) as transport:
            bridge = Bridge(BridgeConfig(task=task, num_envs=num_envs, seed=seed), transport)
            wait_until = time.monotonic() + 30.0
            while bridge.counters.steps < 10 * num_envs:
                if time.monotonic() > wait_until:
                    raise RuntimeError(f"no responder on domain {settings.domain_id} within 30 s")
                bridge.spin_once()
            steps_before = bridge.counters.steps
            start = time.perf_counter()
            deadline = start + seconds
            while time.perf_counter() < deadline:
                bridge.spin_once()
            elapsed = time.perf_counter() - start
            rate = (bridge.counters.steps - steps_before) / elapsed
            if bridge.counters.fallback_steps or bridge.counters.rejected_stale:
                raise RuntimeError(f"benchmark run was not clean: {bridge.counters.as_dict()}")
            return rate
    finally:
        responder.terminate()
        responder.wait(timeout=10)


def run_bench_command(args: argparse.Namespace) -> int:
    from .cli import dds_settings

    settings = dds_settings(args)
    rows = []
    for task in args.task:
        for num_envs in args.num_envs:
            dds = measure_dds(task, num_envs, args.seed, args.seconds, settings, args.transport)
            raw = measure_raw(task, num_envs, args.seed, args.seconds)
            rows.append({"task": task, "num_envs": num_envs, "dds_steps_per_s": dds, "raw_steps_per_s": raw})
    print(f"{'task':<18} {'envs':>4} {'dds steps/s':>12} {'raw steps/s':>12} {'dds/raw':>8}")
    for row in rows:
        ratio = row["dds_steps_per_s"] / row["raw_steps_per_s"]
        print(
            f"{row['task']:<18} {row['num_envs']:>4} {row['dds_steps_per_s']:>12.0f} "
            f"{row['raw_steps_per_s']:>12.0f} {ratio:>8.2f}"
        )
    if args.json:
        rounded = [{k: round(v, 1) if isinstance(v, float) else v for k, v in row.items()} for row in rows]
        if len(rounded) == 1:
            last = {key: rounded[0][key] for key in ("dds_steps_per_s", "raw_steps_per_s")}
        else:
            last = {"results": rounded}
        print(json.dumps(last))
    return 0 if np.all([row["dds_steps_per_s"] > 0 for row in rows]) else 1
