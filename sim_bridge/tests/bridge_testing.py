"""Helpers for the bridge's tests: a bridge in a child process and a scripted learner over DDS."""

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from sim_bridge import msgs
from sim_bridge.bridge import TOPIC_ACTION, TOPIC_ENV_SPEC, TOPIC_OBSERVATION, TOPIC_TRANSITION
from sim_bridge.transport import DdsSettings, Qos
from sim_bridge.transport.cyclone import CycloneTransport

PACKAGE_DIR = Path(__file__).resolve().parents[1]
REPO_ROOT = PACKAGE_DIR.parent
MSG_DIR = REPO_ROOT / "msgs" / "msg"


def child_env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(PACKAGE_DIR), env.get("PYTHONPATH")]))
    env["MUJOCO_GL"] = "disable"
    env.pop("ROS_DOMAIN_ID", None)
    return env


class BridgeProcess:
    """``python -m sim_bridge ...`` in a child process; ``stop`` returns its JSON summary.

    Its output goes to files, not pipes: with --echo it writes more than a pipe holds, and a full
    pipe would block the bridge until the test reads it.
    """

    def __init__(self, *args: str):
        self._stdout = tempfile.TemporaryFile("w+")  # noqa: SIM115 - closed by kill()
        self._stderr = tempfile.TemporaryFile("w+")  # noqa: SIM115 - closed by kill()
        self.process = subprocess.Popen(
            [sys.executable, "-m", "sim_bridge", *args],
            env=child_env(),
            stdout=self._stdout,
            stderr=self._stderr,
            text=True,
        )
        self.stdout = ""
        self.stderr = ""

    def send(self, signum: int = signal.SIGINT) -> None:
        self.process.send_signal(signum)

    def wait_summary(self, timeout_s: float = 20.0) -> dict:
        self.process.wait(timeout=timeout_s)
        self._stdout.seek(0)
        self._stderr.seek(0)
        self.stdout, self.stderr = self._stdout.read(), self._stderr.read()
        assert self.process.returncode == 0, f"bridge exited {self.process.returncode}:\n{self.stderr}"
        return json.loads(self.stdout.strip().splitlines()[-1])

    def stop(self, signum: int = signal.SIGINT) -> dict:
        self.send(signum)
        return self.wait_summary()

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        self._stdout.close()
        self._stderr.close()


class ScriptedLearner:
    """A learner whose every action is chosen by the test; collects what the bridge publishes."""

    def __init__(self, domain_id: int):
        self.transport = CycloneTransport(DdsSettings(domain_id=domain_id))
        self._spec_sub = self.transport.subscription(TOPIC_ENV_SPEC, msgs.EnvSpec, Qos.LATCHED)
        self._observation_sub = self.transport.subscription(TOPIC_OBSERVATION, msgs.Observation, Qos.STREAM)
        self._transition_sub = self.transport.subscription(TOPIC_TRANSITION, msgs.Transition, Qos.STREAM)
        self._action_pub = self.transport.publisher(TOPIC_ACTION, msgs.Action, Qos.STREAM)
        self.specs: list[msgs.EnvSpec] = []
        self.observations: list[msgs.Observation] = []
        self.transitions: list[msgs.Transition] = []

    def poll(self, timeout_s: float = 0.05) -> None:
        self.transport.wait(timeout_s)
        self.specs += self._spec_sub.take()
        self.observations += self._observation_sub.take()
        self.transitions += self._transition_sub.take()

    def wait_until(self, condition: Callable[[], bool], timeout_s: float = 20.0, what: str = "") -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"timed out after {timeout_s} s waiting for {what or condition}: "
                    f"{len(self.specs)} specs, {len(self.observations)} observations, "
                    f"{len(self.transitions)} transitions"
                )
            self.poll()

    def wait_observations(self, count: int, timeout_s: float = 20.0) -> list[msgs.Observation]:
        self.wait_until(lambda: len(self.observations) >= count, timeout_s, f"{count} observations")
        return self.observations

    def wait_transitions(self, count: int, timeout_s: float = 20.0) -> list[msgs.Transition]:
        self.wait_until(lambda: len(self.transitions) >= count, timeout_s, f"{count} transitions")
        return self.transitions

    def quiet_for(self, seconds: float) -> None:
        """Keeps collecting for a while (to show that nothing else arrives)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.poll(0.02)

    def act(self, env_id: int, episode: int, step: int, action) -> None:
        # The bridge publishes once it matched our writer; ours matches its reader on its own,
        # maybe later, and an action published before that would be lost.
        self.wait_until(lambda: self._action_pub.subscriber_count() > 0, what="a reader of the actions")
        self._action_pub.publish(
            msgs.Action(env_id=env_id, episode=episode, step=step, action=[float(a) for a in action])
        )

    def close(self) -> None:
        self.transport.close()


def rust_binary(package: str, binary: str, override_env: str) -> tuple[str | None, str]:
    """(path, "") of a workspace binary built now (debug), or (None, why not).

    ``override_env`` names an environment variable that may point at a prebuilt binary instead.
    """
    override = os.environ.get(override_env)
    if override:
        return (override, "") if os.path.isfile(override) else (None, f"{override_env}={override} is no file")
    if shutil.which("cargo") is None:
        return None, f"no cargo on PATH to build {package}'s {binary}"
    build = subprocess.run(
        ["cargo", "build", "--quiet", "-p", package, "--bin", binary],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
    )
    if build.returncode != 0:
        return None, f"{package}'s {binary} does not build (yet):\n{build.stderr[-3000:]}"
    path = os.path.join(os.environ.get("CARGO_TARGET_DIR", str(REPO_ROOT / "target")), "debug", binary)
    if not os.path.isfile(path):
        return None, f"cargo built {binary} but {path} does not exist"
    return path, ""


def constant_policy(spec):
    """A "trained policy" for the recorder's module:function hook: always 0.3 of the action range."""
    action = spec.action_low + 0.3 * (spec.action_high - spec.action_low)
    return lambda observation: action
