"""Throughput: env-steps/s over DDS against a trivial responder, and raw dm_control stepping.

The responder runs in its own process (``python -m sim_bridge responder``); the bridge runs in
this one. Raw stepping uses the same tasks, seeds and action formula in this process, alternating
with the DDS measurement, so both numbers come from the same run on the same machine.
"""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

from .bridge import Bridge, BridgeConfig, seed_of
from .dds_options import dds_settings
from .envs import TASKS, Env
from .responder import probe_action
from .transport import DdsSettings, open_transport, rclpy_available


def resolve_backend(backend: str) -> str:
    """The transport that ``auto`` opens here."""
    if backend == "auto":
        return "rclpy" if rclpy_available() else "cyclonedds"
    return backend


def add_bench_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", nargs="+", choices=TASKS, default=["point_mass-easy"])
    parser.add_argument("--num-envs", nargs="+", type=int, default=[4])
    parser.add_argument("--seconds", type=float, default=10.0, help="measured time per mode and case")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="end with one JSON line of the results")


class RawStepper:
    """The same envs stepped directly, round robin, with the responder's action formula."""

    def __init__(self, task: str, num_envs: int, seed: int):
        self.envs = [Env(task, seed_of(seed, env_id)) for env_id in range(num_envs)]
        for env in self.envs:
            env.reset()

    def run(self, seconds: float) -> int:
        steps = 0
        deadline = time.perf_counter() + seconds
        while time.perf_counter() < deadline:
            for env_id, env in enumerate(self.envs):
                spec = env.spec
                action = env.clip(probe_action(spec.action_low, spec.action_high, env_id, env.steps))
                result = env.step(action)
                if result.terminal or result.truncated:
                    env.reset()
                steps += 1
        return steps


class DdsStepper:
    """The bridge in this process, the responder in a child process, over real DDS."""

    def __init__(self, task: str, num_envs: int, seed: int, settings: DdsSettings, backend: str):
        command = [
            *(sys.executable, "-m", "sim_bridge", "responder", "--log-level", "WARNING"),
            *("--transport", backend, "--domain-id", str(settings.domain_id)),
            *("--interface", settings.interface),
            *[arg for peer in settings.peers or () for arg in ("--peer", peer)],
            *(["--multicast"] if settings.multicast else []),
        ]
        env = dict(os.environ)
        package_root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [package_root, env.get("PYTHONPATH")]))
        self._responder = subprocess.Popen(command, env=env)
        self._transport = open_transport(backend, settings)
        self.bridge = Bridge(BridgeConfig(task=task, num_envs=num_envs, seed=seed), self._transport)
        self._settings = settings

    def warm_up(self, steps: int, timeout_s: float = 30.0) -> None:
        deadline = time.monotonic() + timeout_s
        while self.bridge.counters.steps < steps:
            if time.monotonic() > deadline:
                raise RuntimeError(
                    f"no responder answered on domain {self._settings.domain_id} in {timeout_s} s"
                )
            self.bridge.spin_once()

    def run(self, seconds: float) -> int:
        before = self.bridge.counters.steps
        deadline = time.perf_counter() + seconds
        while time.perf_counter() < deadline:
            self.bridge.spin_once()
        return self.bridge.counters.steps - before

    def close(self) -> None:
        self._responder.terminate()
        self._responder.wait(timeout=10)
        self._transport.close()
        counters = self.bridge.counters
        if counters.fallback_steps or counters.rejected_stale:
            raise RuntimeError(f"benchmark run was not clean: {counters.as_dict()}")


def measure(task: str, num_envs: int, seed: int, seconds: float, settings: DdsSettings, backend: str):
    """(dds, raw) env-steps/s. The modes alternate in slices of about a second, so that a change
    in the machine's load (it is shared) hits both alike."""
    slices = max(1, round(seconds))
    raw = RawStepper(task, num_envs, seed)
    dds = DdsStepper(task, num_envs, seed, settings, backend)
    try:
        dds.warm_up(20 * num_envs)
        raw.run(0.2)
        dds_steps = raw_steps = 0
        for _ in range(slices):
            dds_steps += dds.run(seconds / slices)
            raw_steps += raw.run(seconds / slices)
    finally:
        dds.close()
    return dds_steps / seconds, raw_steps / seconds


def run_bench_command(args: argparse.Namespace) -> int:
    settings = dds_settings(args)
    transports = list(dict.fromkeys(args.transport))
    several = len(transports) > 1
    rows = []
    for task in args.task:
        for num_envs in args.num_envs:
            for backend in transports:
                dds, raw = measure(task, num_envs, args.seed, args.seconds, settings, backend)
                row = {"task": task, "num_envs": num_envs, "dds_steps_per_s": dds, "raw_steps_per_s": raw}
                if several:
                    row = {"transport": resolve_backend(backend), **row}
                rows.append(row)
    # One transport: the table as it always was; several: a transport column first.
    print(
        (f"{'transport':<11} " if several else "")
        + f"{'task':<18} {'envs':>4} {'dds steps/s':>12} {'raw steps/s':>12} {'dds/raw':>8}"
    )
    for row in rows:
        ratio = row["dds_steps_per_s"] / row["raw_steps_per_s"]
        print(
            (f"{row['transport']:<11} " if several else "")
            + f"{row['task']:<18} {row['num_envs']:>4} {row['dds_steps_per_s']:>12.0f} "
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
