"""ROS 2 user programs for the tests, written with rclpy as a ROS user writes them. Runs in the ROS
Python (``.venv-ros`` from scripts/setup-ros-venv, or a ROS 2 host's), started by tests/ros2_support.py:

    python tests/ros2_peer.py status --domain-id 50         # /learner/status, one JSON line each
    python tests/ros2_peer.py expert --domain-id 51         # /expert/state, one JSON line each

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


def main() -> None:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command", required=True)
    for name in ("status", "expert"):
        sub.add_parser(name).add_argument("--domain-id", type=int, required=True)
    args = parser.parse_args()
    rclpy.init(domain_id=args.domain_id)
    try:
        {"status": status, "expert": expert}[args.command](args)
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
