"""Several hosts feeding one learner: three hosts as Linux network namespaces, each joined by a veth
pair to a port of a Linux bridge (the switch, in a fourth namespace), a MuJoCo bridge on each of
two of them and the learner on the third, DDS pinned to those interfaces with unicast discovery
peers (no multicast, no loopback). Training proceeds with both bridges contributing; cutting one
host's link mid-run (`ip link set down` on its switch port) leaves the learner training on the
other bridge, and the host is picked up again when the link returns.

The namespaces, links and addresses are this test's own and are removed afterwards, even on
failure. The addresses are from 198.18.0.0/15 (RFC 2544, reserved for network tests), on links
that exist only between these namespaces: nothing can leave them. Creating namespaces needs root
(CAP_SYS_ADMIN); without it the test skips and says why (`scripts/multihost-test` runs it by
hand). Domain id 41 (the colcon and multi-host tests own 40-49).

The bridges name only the learner as their discovery peer, so they do not see each other's
EnvSpecs: each counts the other's actions as rejected_unknown_env (harmless, and in its summary).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from conftest import REPO_ROOT, cargo_bin

DOMAIN_ID = 41
PREFIX = "sac_eo-mh"
# One LAN: hosts "l" (learner), "a" and "b" (bridges) on the ports of a Linux bridge (the switch)
# in namespace "sw". Cutting host a's switch port is pulling its cable.
ADDRESSES = {"l": "198.18.41.1", "a": "198.18.41.2", "b": "198.18.41.3"}
ENVS_PER_BRIDGE = 2
# How long host a's link stays down. Shorter than the bridge's DDS participant lease (Cyclone's
# default 10 s) the outage is bridged by retransmissions; longer, the learner drops the host and
# must rediscover it. SAC_EO_MULTIHOST_CUT_S overrides it (e.g. SAC_EO_MULTIHOST_CUT_S=20
# scripts/multihost-test).
CUT_S = float(os.environ.get("SAC_EO_MULTIHOST_CUT_S", "8"))
# Bounds of the phases: each ends as soon as its condition holds.
START_S = 90.0
RECOVER_S = 60.0
# Accepted actions a bridge must count in a phase to have "contributed".
CONTRIBUTION = 40


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


def remove_stale_namespaces() -> None:
    """Namespaces of an earlier run of this test that was killed before its cleanup."""
    for line in ip("netns", "list", check=False).stdout.splitlines():
        name = line.split()[0] if line.split() else ""
        if not name.startswith(PREFIX + "-"):
            continue
        pid = name.split("-")[2]
        if pid.isdigit() and not Path(f"/proc/{pid}").exists():
            ip("netns", "delete", name, check=False)


@dataclass
class Hosts:
    names: dict[str, str] = field(default_factory=dict)

    def ns(self, host: str) -> str:
        return self.names[host]

    def exec(self, host: str, command: list) -> list[str]:
        return ["ip", "netns", "exec", self.ns(host), *[str(part) for part in command]]

    def set_link(self, host: str, up: bool) -> None:
        """Brings host's switch port up or down: its cable plugged in or pulled."""
        ip("-n", self.ns("sw"), "link", "set", f"port-{host}", "up" if up else "down")

    def remove(self) -> None:
        for name in self.names.values():
            ip("netns", "delete", name, check=False)


@pytest.fixture
def hosts():
    if shutil.which("ip") is None:
        pytest.skip("multi-host test: the `ip` command (iproute2) is not installed")
    remove_stale_namespaces()
    made = Hosts()
    probe = f"{PREFIX}-{os.getpid()}-l"
    created = ip("netns", "add", probe, check=False)
    if created.returncode != 0:
        reason = created.stderr.strip() or f"exit {created.returncode}"
        print(f"multi-host test skipped: cannot create a network namespace ({reason})")
        pytest.skip(
            f"multi-host test needs root to create network namespaces ({reason}); "
            "run scripts/multihost-test as root"
        )
    made.names["l"] = probe
    try:
        made.names["sw"] = f"{PREFIX}-{os.getpid()}-sw"
        ip("netns", "add", made.ns("sw"))
        ip("-n", made.ns("sw"), "link", "add", "switch", "type", "bridge")
        ip("-n", made.ns("sw"), "link", "set", "switch", "up")
        for host, address in ADDRESSES.items():
            if host != "l":
                made.names[host] = f"{PREFIX}-{os.getpid()}-{host}"
                ip("netns", "add", made.ns(host))
            ip("-n", made.ns(host), "link", "set", "lo", "up")
            ip(
                "-n",
                made.ns("sw"),
                "link",
                "add",
                f"port-{host}",
                "type",
                "veth",
                "peer",
                "name",
                "eth0",
                "netns",
                made.ns(host),
            )
            ip(
                "-n",
                made.ns("sw"),
                "link",
                "set",
                f"port-{host}",
                "master",
                "switch",
                "up",
            )
            ip("-n", made.ns(host), "addr", "add", f"{address}/24", "dev", "eth0")
            ip("-n", made.ns(host), "link", "set", "eth0", "up")
        reach = (
            subprocess.run(
                made.exec("a", ["ping", "-c", "1", "-W", "2", ADDRESSES["l"]]),
                capture_output=True,
                text=True,
                check=False,
            )
            if shutil.which("ping")
            else None
        )
        assert reach is None or reach.returncode == 0, reach.stdout + reach.stderr
        yield made
    finally:
        made.remove()
        left = [
            name
            for name in made.names.values()
            if name in ip("netns", "list", check=False).stdout
        ]
        assert not left, f"namespaces not removed: {left}"


class Process:
    """A child process whose output goes to a file (a full pipe would block it)."""

    def __init__(
        self, name: str, command: list[str], log_dir: Path, env: dict[str, str]
    ):
        self.name = name
        self.log = log_dir / f"{name}.log"
        self.process = subprocess.Popen(
            command,
            stdout=self.log.open("w"),
            stderr=subprocess.STDOUT,
            env=env,
            cwd=REPO_ROOT,
        )

    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self) -> int:
        if self.alive():
            self.process.send_signal(signal.SIGTERM)
        try:
            return self.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait()


def accepted_actions(bridge: Process) -> int:
    """Actions from the learner the bridge stepped with (its --echo lines)."""
    count = 0
    for line in bridge.text().splitlines():
        if line.startswith('{"topic": "/sac_eo/action"') and '"accepted": true' in line:
            count += 1
    return count


def learner_status(run_dir: Path) -> dict[str, str]:
    metrics = run_dir / "metrics.csv"
    lines = metrics.read_text().splitlines() if metrics.is_file() else []
    if len(lines) < 2:
        return {}
    return dict(zip(lines[0].split(","), lines[-1].split(","), strict=False))


def test_learner_trains_from_two_hosts_and_survives_a_cut_link(
    hosts: Hosts, tmp_path: Path
) -> None:
    learner_bin = cargo_bin("sac_eo_nodes", "learner")
    # The bridge of this checkout, whatever the venv's editable install points at.
    python_path = os.pathsep.join(
        filter(None, [str(REPO_ROOT / "sim_bridge"), os.environ.get("PYTHONPATH")])
    )
    env = {
        **os.environ,
        "PYTHONPATH": python_path,
        "PYTHONUNBUFFERED": "1",
        "MUJOCO_GL": "disable",
    }
    env.pop("ROS_DOMAIN_ID", None)
    env.pop("SAC_EO_DDS_NETWORKS", None)
    params = tmp_path / "multihost.yaml"
    params.write_text(
        "learner:\n  ros__parameters:\n"
        f"    domain_id: {DOMAIN_ID}\n    dds_networks: [{ADDRESSES['l']}]\n    status_rate_hz: 4.0\n"
    )
    run_dir = tmp_path / "run"
    processes: dict[str, Process] = {}
    timeline: list[str] = []
    started = time.monotonic()

    def note(event: str) -> None:
        line = f"{time.monotonic() - started:6.1f} s  {event}"
        timeline.append(line)
        print(line)

    def report() -> str:
        logs = "\n".join(
            f"--- {p.name} (tail)\n{p.text()[-3000:]}" for p in processes.values()
        )
        return "\n".join(timeline) + f"\nstatus: {learner_status(run_dir)}\n{logs}"

    def wait_until(condition, timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            for process in processes.values():
                assert process.alive(), (
                    f"{process.name} exited during: {what}\n{report()}"
                )
            assert time.monotonic() < deadline, (
                f"timed out after {timeout_s} s: {what}\n{report()}"
            )
            time.sleep(0.5)
        note(what)

    try:
        processes["learner"] = Process(
            "learner",
            hosts.exec(
                "l",
                [
                    learner_bin,
                    "--ros-args",
                    "--params-file",
                    REPO_ROOT / "nodes/sac_eo_nodes/params/quickstart.yaml",
                    "--params-file",
                    params,
                    "-p",
                    f"run_dir:={run_dir}",
                ],
            ),
            tmp_path,
            env,
        )
        for index, host in enumerate(("a", "b")):
            processes[host] = Process(
                f"bridge-{host}",
                hosts.exec(
                    host,
                    [
                        sys.executable,
                        "-m",
                        "sim_bridge",
                        "--task",
                        "point_mass-easy",
                        "--num-envs",
                        ENVS_PER_BRIDGE,
                        "--first-env-id",
                        index * ENVS_PER_BRIDGE,
                        "--seed",
                        index * 100,
                        "--domain-id",
                        DOMAIN_ID,
                        "--interface",
                        ADDRESSES[host],
                        "--peer",
                        ADDRESSES["l"],
                        "--echo",
                    ],
                ),
                tmp_path,
                env,
            )
        a, b = processes["a"], processes["b"]

        wait_until(
            lambda: (
                accepted_actions(a) >= CONTRIBUTION
                and accepted_actions(b) >= CONTRIBUTION
            ),
            START_S,
            "both bridges step with the learner's actions",
        )
        wait_until(
            lambda: learner_status(run_dir).get("phase") == "training",
            START_S,
            "the learner is training",
        )
        status = learner_status(run_dir)
        steps_before, updates_before = int(status["env_steps"]), int(status["updates"])
        hosts.set_link("a", up=False)
        note(
            f"link to host a down (a: {accepted_actions(a)} actions, b: {accepted_actions(b)})"
        )
        # Actions already on their way may still land; after that, host a gets nothing.
        time.sleep(2.0)
        a_at_cut, b_at_cut = accepted_actions(a), accepted_actions(b)
        time.sleep(CUT_S - 2.0)
        for process in processes.values():
            assert process.alive(), (
                f"{process.name} exited while the link was down\n{report()}"
            )
        status = learner_status(run_dir)
        note(
            f"after {CUT_S:.0f} s cut: env_steps {steps_before} -> {status['env_steps']}, updates "
            f"{updates_before} -> {status['updates']}, a +{accepted_actions(a) - a_at_cut}, "
            f"b +{accepted_actions(b) - b_at_cut}"
        )
        assert accepted_actions(a) == a_at_cut, (
            f"host a got actions through a cut link\n{report()}"
        )
        assert accepted_actions(b) - b_at_cut >= CONTRIBUTION, report()
        assert int(status["env_steps"]) - steps_before >= CONTRIBUTION, report()
        assert int(status["updates"]) > updates_before, report()
        assert status["phase"] == "training", report()

        hosts.set_link("a", up=True)
        note("link to host a up")
        a_back = accepted_actions(a)
        wait_until(
            lambda: accepted_actions(a) - a_back >= CONTRIBUTION,
            RECOVER_S,
            "host a steps with the learner's actions again",
        )
        b_now = accepted_actions(b)
        wait_until(
            lambda: accepted_actions(b) - b_now >= CONTRIBUTION,
            30,
            "host b still does too",
        )
    finally:
        codes = {name: process.stop() for name, process in processes.items()}
    assert codes == {"learner": 0, "a": 0, "b": 0}, f"exit codes {codes}\n{report()}"
    status = learner_status(run_dir)
    note(
        f"stopped: {status.get('env_steps')} env steps, {status.get('updates')} updates"
    )
    summaries = {
        name: json.loads(processes[name].text().strip().splitlines()[-1])
        for name in ("a", "b")
    }
    print(json.dumps(summaries))
    assert status["phase"] == "stopped"
    dropped = {
        key: value for key, value in status.items() if key.startswith("dropped_")
    }
    print(f"learner drop counters: {dropped}")
