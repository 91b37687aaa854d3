"""Helpers of the end-to-end tests and benchmark: the suite's real processes (MuJoCo bridge, Rust
learner, bag_replay) as children, and an independent /learner/status subscriber (cyclonedds in
Python, the bridge package's message types) that knows nothing of the Rust side.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
# The ROS Python that scripts/setup-ros-venv makes (rclpy on Fast DDS, sac_eo_msgs).
ROS_VENV_PYTHON = REPO_ROOT / ".venv-ros" / "bin" / "python"
BRIDGE_PACKAGE_DIR = REPO_ROOT / "sim_bridge"
# From the repository root `sim_bridge` would be the folder holding the package (a namespace
# package), not the package.
if str(BRIDGE_PACKAGE_DIR) not in sys.path:
    sys.path.insert(0, str(BRIDGE_PACKAGE_DIR))

import numpy as np
from sim_bridge.envs import Env
from sim_bridge.transport import DdsSettings, Qos
from sim_bridge.transport.cyclone import CycloneTransport

from sim_bridge import msgs

STATUS_TOPIC = "/learner/status"
EXPERTS_DIR = REPO_ROOT / "bags" / "experts"


def child_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        filter(None, [str(BRIDGE_PACKAGE_DIR), env.get("PYTHONPATH")])
    )
    env["MUJOCO_GL"] = "disable"
    env["PYTHONUNBUFFERED"] = "1"
    # Every process gets its domain id on its command line; nothing from the caller's shell.
    env.pop("ROS_DOMAIN_ID", None)
    env.pop("SAC_EO_DDS_NETWORKS", None)
    return env


class Child:
    """A child process whose output goes to a log file (a full pipe would block it)."""

    def __init__(self, name: str, command: list, log_dir: Path):
        self.name = name
        self.command = [str(part) for part in command]
        self.log = log_dir / f"{name}.log"
        with self.log.open("w") as log:
            self.process = subprocess.Popen(
                self.command,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=child_env(),
                cwd=log_dir,
            )

    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self, signum: int = signal.SIGTERM, timeout_s: float = 60.0) -> int:
        """Sends signum (if still running) and waits; kills it after timeout_s."""
        if self.alive():
            self.process.send_signal(signum)
        try:
            return self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            raise AssertionError(
                f"{self.name} ignored signal {signum} for {timeout_s} s:\n{self.text()[-3000:]}"
            )

    def kill(self) -> None:
        if self.alive():
            self.process.kill()
            self.process.wait()


class Children:
    """The child processes of one test, each logging into `log_dir`; `kill_all` ends them."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.started: list[Child] = []

    def start(self, name: str, command: list) -> Child:
        child = Child(name, command, self.log_dir)
        self.started.append(child)
        return child

    def kill_all(self) -> None:
        for child in reversed(self.started):
            child.kill()


def bridge_command(
    task: str, domain_id: int, num_envs: int = 1, seed: int = 0, *extra
) -> list:
    return [
        sys.executable,
        *("-m", "sim_bridge", "--task", task, "--num-envs", num_envs, "--seed", seed),
        *("--domain-id", domain_id, "--log-level", "WARNING", *extra),
    ]


def learner_command(
    learner: Path, run_dir: Path, domain_id: int, params: dict, resume: bool = False
) -> list:
    """`learner [--resume RUN_DIR] --ros-args -p name:=value ...` (run_dir and domain_id set here)."""
    command: list = [learner, *(["--resume", run_dir] if resume else []), "--ros-args"]
    for name, value in {"domain_id": domain_id, "run_dir": run_dir, **params}.items():
        command += ["-p", f"{name}:={value}"]
    return command


class StatusListener:
    """/learner/status over cyclonedds (reliable, volatile): every LearnerStatus received, in order."""

    def __init__(self, domain_id: int):
        self.transport = CycloneTransport(DdsSettings(domain_id=domain_id))
        self._subscription = self.transport.subscription(
            STATUS_TOPIC, msgs.LearnerStatus, Qos.STREAM
        )
        self.received: list[msgs.LearnerStatus] = []

    def poll(self, timeout_s: float = 0.2) -> None:
        self.transport.wait(timeout_s)
        self.received += self._subscription.take()

    @property
    def last(self) -> msgs.LearnerStatus | None:
        return self.received[-1] if self.received else None

    def wait_until(
        self,
        condition: Callable[[msgs.LearnerStatus], bool],
        timeout_s: float,
        what: str,
        alive: tuple[Child, ...] = (),
        shown: tuple[Child, ...] = (),
    ) -> msgs.LearnerStatus:
        """The first status from now on that satisfies condition; fails naming what it waited for.

        Every child in alive must stay up meanwhile; a timeout shows their output and shown's."""
        deadline = time.monotonic() + timeout_s
        seen = len(self.received)
        while True:
            for status in self.received[seen:]:
                if condition(status):
                    return status
            seen = len(self.received)
            for child in alive:
                assert child.alive(), (
                    f"{child.name} exited while waiting for {what}:\n{child.text()[-4000:]}"
                )
            assert time.monotonic() < deadline, (
                f"timed out after {timeout_s} s waiting for {what}; last status: {self.last}\n"
                + "\n".join(
                    f"--- {child.name}\n{child.text()[-3000:]}"
                    for child in (*alive, *shown)
                )
            )
            self.poll()

    def close(self) -> None:
        self.transport.close()


def random_policy_returns(task: str, episodes: int, seed: int) -> list[float]:
    """Returns of uniformly random actions on the bridge's own environment class, in-process."""
    rng = np.random.default_rng(seed)
    returns = []
    for episode in range(episodes):
        env = Env(task, seed + episode)
        env.reset()
        total = 0.0
        while True:
            result = env.step(rng.uniform(env.spec.action_low, env.spec.action_high))
            total += result.reward
            if result.terminal or result.truncated:
                break
        returns.append(total)
    return returns
