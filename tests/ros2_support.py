"""Helpers of the ROS 2 tests (tests/test_ros2_*.py): the ROS Python that has rclpy and the
rosidl-built sac_eo_msgs, and rclpy programs (tests/ros2_peer.py) as child processes whose JSON
lines the tests read.

The ROS Python is $SAC_EO_ROS_PYTHON, else .venv-ros/bin/python (scripts/setup-ros-venv makes it;
scripts/test does so before pytest). Without one the tests skip, saying how to get it; under CI
(CI=true) they fail instead, so a CI run can never pass with them silently skipped.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from e2e_support import REPO_ROOT, ROS_VENV_PYTHON, Child

from sim_bridge import msgs

PEER = REPO_ROOT / "tests" / "ros2_peer.py"


def ros_python() -> Path:
    """The ROS Python, checked once per test session; skips (or fails under CI) without it."""
    global _checked
    candidate = Path(os.environ.get("SAC_EO_ROS_PYTHON", ROS_VENV_PYTHON))
    if _checked is None:
        problem = None
        if not candidate.is_file():
            problem = f"no ROS Python at {candidate}"
        else:
            result = subprocess.run(
                [
                    str(candidate),
                    "-c",
                    "import rclpy, sac_eo_msgs.msg, sensor_msgs.msg",
                ],
                capture_output=True,
                text=True,
                check=False,
            )
            if result.returncode != 0:
                problem = f"{candidate} cannot import rclpy and sac_eo_msgs:\n{result.stderr[-2000:]}"
        _checked = problem or ""
    if _checked:
        message = f"{_checked} (make it with scripts/setup-ros-venv, or set SAC_EO_ROS_PYTHON)"
        if os.environ.get("CI") == "true":
            pytest.fail(message)
        pytest.skip(message)
    return candidate


_checked: str | None = None


def ros_bridge_command(
    task: str, domain_id: int, num_envs: int = 1, seed: int = 0, *extra
) -> list:
    """The bridge on rclpy, started as a user starts it (``--transport rclpy``)."""
    return [
        ros_python(),
        *("-m", "sim_bridge", "--task", task, "--num-envs", num_envs, "--seed", seed),
        *(
            "--domain-id",
            domain_id,
            "--transport",
            "rclpy",
            "--log-level",
            "INFO",
            *extra,
        ),
    ]


def peer_command(command: str, domain_id: int, *extra) -> list:
    return [ros_python(), PEER, command, "--domain-id", domain_id, *extra]


class JsonLines:
    """A child's stdout as JSON lines, read as they come (the child writes to its log file)."""

    def __init__(self, child: Child):
        self.child = child
        self._offset = 0
        self._partial = ""
        self.lines: list[dict] = []

    def read(self) -> list[dict]:
        with self.child.log.open("r", errors="replace") as log:
            log.seek(self._offset)
            text = log.read()
            self._offset = log.tell()
        text = self._partial + text
        *complete, self._partial = text.split("\n")
        new = []
        for line in complete:
            if line.startswith("{"):
                try:
                    new.append(json.loads(line))
                except json.JSONDecodeError:
                    continue
        self.lines += new
        return new

    def wait_for(
        self, condition: Callable[[dict], bool], timeout_s: float, what: str
    ) -> dict:
        deadline = time.monotonic() + timeout_s
        seen = 0
        while True:
            self.read()
            for line in self.lines[seen:]:
                if condition(line):
                    return line
            seen = len(self.lines)
            assert self.child.alive(), (
                f"{self.child.name} exited waiting for {what}:\n{self.child.text()[-3000:]}"
            )
            assert time.monotonic() < deadline, (
                f"timed out after {timeout_s} s waiting for {what}:\n{self.child.text()[-3000:]}"
            )
            time.sleep(0.05)


def from_plain(message_class: type, values: dict):
    """A sim_bridge.msgs dataclass from tests/ros2_peer.py's JSON of the generated message."""
    import dataclasses

    kwargs = {}
    for f in dataclasses.fields(message_class):
        value = values[f.name]
        if isinstance(f.type, type) and dataclasses.is_dataclass(f.type):
            value = from_plain(f.type, value)
        kwargs[f.name] = value
    return message_class(**kwargs)


class RclpyStatusListener:
    """/learner/status through an rclpy subscriber in its own process (tests/ros2_peer.py status):
    the same waiting interface as e2e_support.StatusListener."""

    def __init__(
        self,
        domain_id: int,
        log_dir: Path,
        name: str = "rclpy-status",
        prefix: tuple = (),
    ):
        self.child = Child(name, [*prefix, *peer_command("status", domain_id)], log_dir)
        self.lines = JsonLines(self.child)
        self.lines.wait_for(
            lambda line: line.get("ready") == "status", 30, "the rclpy subscriber"
        )
        self.received: list[msgs.LearnerStatus] = []

    def poll(self, timeout_s: float = 0.2) -> None:
        time.sleep(timeout_s)
        for line in self.lines.read():
            if line.get("topic") == "/learner/status":
                self.received.append(from_plain(msgs.LearnerStatus, line["msg"]))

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
        deadline = time.monotonic() + timeout_s
        seen = len(self.received)
        while True:
            for status in self.received[seen:]:
                if condition(status):
                    return status
            seen = len(self.received)
            for child in (*alive, self.child):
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
        self.child.stop(timeout_s=10)


__all__ = [
    "JsonLines",
    "RclpyStatusListener",
    "from_plain",
    "peer_command",
    "ros_bridge_command",
    "ros_python",
]
