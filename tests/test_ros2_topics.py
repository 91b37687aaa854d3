"""The suite's topics as a ROS 2 user sees them through rclpy (Fast DDS) with the rosidl-built
sac_eo_msgs: `bag_replay` (RustDDS) of a shipped expert bag reaches an rclpy subscriber of
sac_eo_msgs/msg/ExpertState with every value exactly as recorded (read independently here with
rosbags). Real processes, loopback only; domain ids 50-59 belong to the ROS 2 tests.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import cargo_bin
from e2e_support import EXPERTS_DIR, Child
from ros2_support import JsonLines, peer_command, ros_python

from sim_bridge import msgs

DOMAIN_ID = 52
TASK = "cartpole-swingup"


@pytest.fixture(scope="module")
def bag_replay() -> Path:
    return cargo_bin("sac_eo_nodes", "bag_replay")


def recorded_expert_states(bag: Path) -> list[dict]:
    """/expert/state of a bag as rosbags decodes it, in log-time order."""
    from rosbags.highlevel import AnyReader

    typestore = msgs.rosbags_typestore()
    states = []
    with AnyReader([bag], default_typestore=typestore) as reader:
        connections = [c for c in reader.connections if c.topic == "/expert/state"]
        for connection, _, data in reader.messages(connections=connections):
            message = reader.deserialize(data, connection.msgtype)
            states.append(
                {
                    "header": {
                        "stamp": {
                            "sec": message.header.stamp.sec,
                            "nanosec": message.header.stamp.nanosec,
                        },
                        "frame_id": message.header.frame_id,
                    },
                    "episode": message.episode,
                    "step": message.step,
                    "state": message.state.tolist(),
                    "terminal": message.terminal,
                }
            )
    return states


def test_bag_replay_reaches_an_rclpy_subscriber_with_exact_values(
    bag_replay: Path, tmp_path: Path
) -> None:
    ros_python()
    bag = EXPERTS_DIR / TASK
    recorded = recorded_expert_states(bag)
    assert len(recorded) == 4 * 1001
    listener = Child("rclpy-expert", peer_command("expert", DOMAIN_ID), tmp_path)
    lines = JsonLines(listener)
    try:
        lines.wait_for(
            lambda line: line.get("ready") == "expert", 30, "the rclpy subscriber"
        )
        replay = Child(
            "bag_replay",
            [
                bag_replay,
                bag,
                *(
                    "--as-fast-as-possible",
                    "--topics",
                    "/expert/state",
                    "--domain-id",
                    DOMAIN_ID,
                ),
            ],
            tmp_path,
        )
        assert replay.process.wait(timeout=120) == 0, replay.text()
        assert f"published {len(recorded)} messages on 1 topics" in replay.text(), (
            replay.text()
        )
        lines.wait_for(
            lambda line: (
                sum(1 for seen in lines.lines if seen.get("topic") == "/expert/state")
                >= len(recorded)
            ),
            30,
            f"{len(recorded)} expert states at the rclpy subscriber",
        )
        received = [
            line["msg"] for line in lines.lines if line.get("topic") == "/expert/state"
        ]
        assert len(received) == len(recorded)
        # Reliable and in order, every float bit for bit (JSON carries repr floats exactly).
        for index, (got, want) in enumerate(zip(received, recorded, strict=True)):
            assert got == want, (index, got, want)
    finally:
        listener.stop(timeout_s=10)
