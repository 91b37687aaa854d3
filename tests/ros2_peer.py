"""ROS 2 user programs for the tests, written with rclpy as a ROS user writes them. Runs in the ROS
Python (``.venv-ros`` from scripts/setup-ros-venv, or a ROS 2 host's), started by tests/ros2_support.py:

    python tests/ros2_peer.py status --domain-id 50         # /learner/status, one JSON line each
    python tests/ros2_peer.py expert --domain-id 51         # /expert/state, one JSON line each
    python tests/ros2_peer.py joints --domain-id 55 --count 100 --rate 100 --malformed-after 50
                                                            # a robot arm's /joint_states

Every received message is one JSON line on stdout: {"topic": ..., "msg": {...}}, with floats as
Python writes them (repr: they read back bit for bit).
"""

from __future__ import annotations

import argparse
import array
import json
import os
import signal
from pathlib import Path

# On this host only, as docs/ros2-host.md tells a ROS user: the bridge's loopback profile for Fast
# DDS (every socket on 127.0.0.1, unicast discovery, no multicast), and no LOCALHOST range (with
# it rmw_fastrtps replaces the profile's transports by its own, which bind other interfaces too).
if not os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE"):
    os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(
        Path(__file__).resolve().parents[1] / "sim_bridge" / "fastdds-loopback.xml"
    )
    os.environ.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)

import rclpy
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

RELIABLE_DEEP = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_ALL,
)


def plain(message):
    """A generated message as JSON-able data, field by field."""
    if hasattr(message, "get_fields_and_field_types"):
        return {
            name: plain(getattr(message, name))
            for name in message.get_fields_and_field_types()
        }
    if isinstance(message, array.array):
        return message.tolist()
    if isinstance(message, (list, tuple)):
        return [plain(value) for value in message]
    if hasattr(message, "tolist"):
        return message.tolist()
    return message


def print_line(topic: str, message) -> None:
    print(json.dumps({"topic": topic, "msg": plain(message)}), flush=True)


def spin_until_signal(node: Node) -> None:
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    signal.signal(signal.SIGINT, lambda *_: stop.append(True))
    while not stop and rclpy.ok():
        rclpy.spin_once(node, timeout_sec=0.1)


def status(args) -> None:
    from sac_eo_msgs.msg import LearnerStatus

    node = Node("status_listener")
    node.create_subscription(
        LearnerStatus,
        "/learner/status",
        lambda message: print_line("/learner/status", message),
        RELIABLE_DEEP,
    )
    print(json.dumps({"ready": "status"}), flush=True)
    spin_until_signal(node)


def expert(args) -> None:
    from sac_eo_msgs.msg import ExpertState

    node = Node("expert_listener")
    node.create_subscription(
        ExpertState,
        "/expert/state",
        lambda message: print_line("/expert/state", message),
        RELIABLE_DEEP,
    )
    print(json.dumps({"ready": "expert"}), flush=True)
    spin_until_signal(node)


JOINTS = ("root_x", "root_y")


def joints(args) -> None:
    """A robot arm driver's stand-in: sensor_msgs/JointState on /joint_states at --rate Hz,
    position = (k * 0.01, -k * 0.01) and velocity = (1, -1) for message k, the joint names in a
    new random order every message (what the name selector is for); after --malformed-after
    messages one with a joint missing. Waits for a subscriber first, prints
    {"published": N, "malformed": M} when done and keeps the writer alive until SIGTERM."""
    import random
    import time

    from sensor_msgs.msg import JointState

    node = Node("arm_driver")
    publisher = node.create_publisher(
        JointState,
        "/joint_states",
        QoSProfile(
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
            history=HistoryPolicy.KEEP_LAST,
            depth=100,
        ),
    )
    while publisher.get_subscription_count() == 0:
        rclpy.spin_once(node, timeout_sec=0.05)
    # The subscriber's side of the match may complete a moment later.
    time.sleep(0.5)
    print(json.dumps({"ready": "joints"}), flush=True)
    shuffle = random.Random(0)
    period = 1.0 / args.rate
    next_at = time.monotonic()
    malformed = 0
    for k in range(args.count):
        if k == args.malformed_after:
            bad = JointState()
            bad.header.stamp = node.get_clock().now().to_msg()
            bad.name = ["root_x", "gripper"]
            bad.position = [0.0, 0.0]
            bad.velocity = [0.0, 0.0]
            publisher.publish(bad)
            malformed += 1
        order = list(range(len(JOINTS)))
        shuffle.shuffle(order)
        message = JointState()
        message.header.stamp = node.get_clock().now().to_msg()
        message.name = [JOINTS[j] for j in order]
        values = {"root_x": (k * 0.01, 1.0), "root_y": (-k * 0.01, -1.0)}
        message.position = [values[JOINTS[j]][0] for j in order]
        message.velocity = [values[JOINTS[j]][1] for j in order]
        publisher.publish(message)
        next_at += period
        time.sleep(max(0.0, next_at - time.monotonic()))
    print(json.dumps({"published": args.count, "malformed": malformed}), flush=True)
    spin_until_signal(node)


def main() -> None:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command", required=True)
    for name in ("status", "expert", "joints"):
        command = sub.add_parser(name)
        command.add_argument("--domain-id", type=int, required=True)
        if name == "joints":
            command.add_argument("--count", type=int, required=True)
            command.add_argument("--rate", type=float, default=100.0)
            command.add_argument("--malformed-after", type=int, default=-1)
    args = parser.parse_args()
    rclpy.init(domain_id=args.domain_id)
    try:
        {"status": status, "expert": expert, "joints": joints}[args.command](args)
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
