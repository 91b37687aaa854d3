"""No packet leaves loopback: the suite's three DDS stacks (Fast DDS under rclpy, Cyclone DDS in the
cyclonedds bridge, RustDDS in the learner) training together with their default settings, on a
host that has a second, routed interface, send nothing through it.

The host is a network namespace of this test's own with `lo` and one veth link (198.18.52.1/24,
RFC 2544 test addresses, default route through it) to a second namespace; IPv6 is off on the
link so that the kernel itself sends nothing there. In it run the learner, an rclpy bridge (env
ids 0-1), a cyclonedds bridge (env ids 2-3) and an rclpy /learner/status subscriber, until the
learner has trained on steps of both bridges. Then:

- the veth link's transmit counter has not moved (and the far end received nothing): every
  packet of the run went over loopback;
- a control: an rclpy participant with Fast DDS's defaults (no profile), started afterwards,
  does send packets through the link (multicast discovery): the counter would have seen a leak;
- every socket of every process is listed with the address it is bound to. Fast DDS (pinned by
  the bridge's generated profile) and RustDDS (the learner; the vendored copy binds the one
  pinned network) bind every socket to 127.0.0.1; none of the processes has a socket bound to
  the link's address. Cyclone DDS's receive sockets are bound to the wildcard address (0.0.0.0:
  Cyclone 11 has no setting that binds its unicast receive sockets to the selected interface),
  so what keeps its traffic on loopback is that it sends only through the selected interface,
  which the counter checks.

Needs root for the namespaces (CI has it); skips otherwise. Domain id 53.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest
from conftest import cargo_bin
from e2e_support import Child, bridge_command, learner_command
from ros2_support import RclpyStatusListener, ros_bridge_command, ros_python

DOMAIN_ID = 53
TASK = "point_mass-easy"
PREFIX = "sac_eo-lo"
STEPPED = '{"topic": "/sac_eo/transition"'
LINK_ADDRESS = "198.18.52.1"
FAR_ADDRESS = "198.18.52.2"
PARAMS = {
    "status_rate_hz": 4.0,
    "eval_interval_steps": 0,
    "expert_topic": "true",
    "sac.hidden": 32,
    "sac.batch_size": 32,
    "sac.model_batch_size": 32,
    "sac.learning_starts": 200,
    "sac.random_steps": 200,
    "sac.threads": 1,
}


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


@pytest.fixture
def host():
    """(namespace under test, far namespace); removed afterwards."""
    if shutil.which("ip") is None:
        pytest.skip("loopback test: the `ip` command (iproute2) is not installed")
    names = (f"{PREFIX}-{os.getpid()}-h", f"{PREFIX}-{os.getpid()}-x")
    created = ip("netns", "add", names[0], check=False)
    if created.returncode != 0:
        pytest.skip(
            f"loopback test needs root to create network namespaces ({created.stderr.strip()})"
        )
    try:
        ip("netns", "add", names[1])
        for name in names:
            ip("-n", name, "link", "set", "lo", "up")
        ip(
            "-n",
            names[0],
            "link",
            "add",
            "eth0",
            "type",
            "veth",
            "peer",
            "name",
            "eth0",
            "netns",
            names[1],
        )
        for name, address in zip(names, (LINK_ADDRESS, FAR_ADDRESS), strict=True):
            subprocess.run(
                [
                    "ip",
                    "netns",
                    "exec",
                    name,
                    "sh",
                    "-c",
                    # No IPv6 on the link: the kernel would send router solicitations there.
                    "echo 1 > /proc/sys/net/ipv6/conf/all/disable_ipv6",
                ],
                check=True,
            )
            ip("-n", name, "addr", "add", f"{address}/24", "dev", "eth0")
            ip("-n", name, "link", "set", "eth0", "up")
        ip("-n", names[0], "route", "add", "default", "via", FAR_ADDRESS)
        yield names
    finally:
        for name in names:
            ip("netns", "delete", name, check=False)


def link_counter(namespace: str, counter: str) -> int:
    result = ip("-n", namespace, "-s", "-j", "link", "show", "eth0")
    import json

    stats = json.loads(result.stdout)[0]["stats64"]
    return stats[counter]["packets"]


def bound_sockets(pid: int) -> list[tuple[str, str]]:
    """(protocol, local address:port) of every UDP and TCP socket the process holds."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    sockets = []
    for protocol in ("udp", "udp6", "tcp", "tcp6"):
        table = Path(f"/proc/{pid}/net/{protocol}")
        for line in table.read_text().splitlines()[1:]:
            fields = line.split()
            if fields[9] in inodes:
                sockets.append((protocol, decode_address(fields[1])))
    return sockets


def decode_address(hex_address: str) -> str:
    address, port = hex_address.split(":")
    if len(address) == 8:
        octets = bytes.fromhex(address)[::-1]
        text = ".".join(str(octet) for octet in octets)
    else:
        words = [bytes.fromhex(address[i : i + 8])[::-1].hex() for i in range(0, 32, 8)]
        text = "[" + ":".join(words) + "]"
    return f"{text}:{int(port, 16)}"


def test_no_packet_leaves_loopback(host, tmp_path: Path) -> None:
    ros_python()
    learner_bin = cargo_bin("sac_eo_nodes", "learner")
    inside = ("ip", "netns", "exec", host[0])
    children: list[Child] = []

    def start(name: str, command: list) -> Child:
        child = Child(name, [*inside, *command], tmp_path)
        children.append(child)
        return child

    status = RclpyStatusListener(DOMAIN_ID, tmp_path, prefix=inside)
    sent_before = link_counter(host[0], "tx")
    received_before = link_counter(host[1], "rx")
    try:
        learner = start(
            "learner", learner_command(learner_bin, tmp_path / "run", DOMAIN_ID, PARAMS)
        )
        rclpy_bridge = start(
            "bridge-rclpy", ros_bridge_command(TASK, DOMAIN_ID, 2, 0, "--echo")
        )
        cyclone_bridge = start(
            "bridge-cyclonedds",
            bridge_command(
                TASK,
                DOMAIN_ID,
                2,
                0,
                "--first-env-id",
                "2",
                "--transport",
                "cyclonedds",
                "--echo",
            ),
        )
        bridges = (rclpy_bridge, cyclone_bridge)
        # Both bridges stepped by the learner: each echoes what it publishes (--echo), and a
        # Transition is a step with the learner's action.
        deadline = time.monotonic() + 90
        while not all(STEPPED in bridge.text() for bridge in bridges):
            for child in (learner, *bridges):
                assert child.alive(), f"{child.name} exited:\n{child.text()[-3000:]}"
            assert time.monotonic() < deadline, (
                "no step from both bridges in 90 s:\n"
                + "\n".join(
                    f"--- {child.name}\n{child.text()[-2000:]}"
                    for child in (learner, *bridges)
                )
            )
            time.sleep(0.2)
        status.wait_until(
            lambda s: s.phase == "training" and s.updates > 0 and s.env_steps >= 600,
            120,
            "training",
            (learner, *bridges),
        )
        processes = {
            "learner (RustDDS)": learner,
            "bridge (rclpy, Fast DDS)": rclpy_bridge,
            "bridge (cyclonedds)": cyclone_bridge,
            "status subscriber (rclpy, Fast DDS)": status.child,
        }
        bound = {
            name: bound_sockets(child.process.pid) for name, child in processes.items()
        }
        for name, sockets in bound.items():
            print(f"{name}: {' '.join(f'{p}/{a}' for p, a in sorted(sockets))}")
        time.sleep(1.0)
        for bridge in bridges:
            assert bridge.stop(timeout_s=30) == 0, bridge.text()
        assert learner.stop() == 0, learner.text()
        # Both bridges were stepped by the learner.
        for bridge in bridges:
            summary = bridge.text().strip().splitlines()[-1]
            assert '"steps": 0,' not in summary, (bridge.name, summary)
    finally:
        for child in children:
            child.kill()
        status.close()

    sent = link_counter(host[0], "tx") - sent_before
    received = link_counter(host[1], "rx") - received_before
    assert sent == 0 and received == 0, (
        f"{sent} packets sent on the routed link ({received} arrived)"
    )
    for name, sockets in bound.items():
        assert sockets, f"{name} holds no socket (not the process that talks DDS?)"
        for protocol, address in sockets:
            assert not address.startswith(LINK_ADDRESS), (name, protocol, address)
        if "Fast DDS" in name or "RustDDS" in name:
            assert all(address.startswith("127.0.0.1:") for _, address in sockets), (
                name,
                sockets,
            )

    # The counter does see DDS traffic: an rclpy participant with Fast DDS's defaults (SUBNET
    # discovery range, no profile) announces itself by multicast through the routed link.
    control_env = {
        key: value
        for key, value in os.environ.items()
        if key
        not in (
            "FASTRTPS_DEFAULT_PROFILES_FILE",
            "ROS_AUTOMATIC_DISCOVERY_RANGE",
            "ROS_LOCALHOST_ONLY",
        )
    }
    before = link_counter(host[0], "tx")
    control = f"import rclpy, time; rclpy.init(domain_id={DOMAIN_ID}); rclpy.create_node('control'); time.sleep(4)"
    subprocess.run(
        [*inside, str(ros_python()), "-c", control],
        env=control_env,
        check=True,
        timeout=60,
    )
    leaked = link_counter(host[0], "tx") - before
    assert leaked > 0, (
        "a participant with Fast DDS's defaults sent nothing on the link: the counter shows nothing"
    )
    print(
        f"control: Fast DDS without the profile sent {leaked} packets on the routed link in 4 s"
    )
