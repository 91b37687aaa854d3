"""A robot's driver as the learner's live expert input: an rclpy process (Fast DDS) publishes
sensor_msgs/JointState on /joint_states, as a real arm's driver does, with the joint names in a
new order in every message, and the Rust learner (RustDDS) turns it into expert trajectories
through a mapping file (`expert_live_mapping`, the `expert_mapping` format: joints selected by
name, `[episodes] states` per trajectory). One malformed message (a joint missing) is counted in
`dropped_expert_states` and logged once, naming topic and field, and the learner goes on.
/learner/status is read by an rclpy subscriber. An rclpy bridge on point_mass-easy gives the
learner its EnvSpec (the expert's state is its observation: x, y and their velocities).

The ROS Python comes from scripts/setup-ros-venv (tests/ros2_support.py). Domain ids 50-59
belong to the ROS 2 tests. Real processes, loopback only.
"""

from __future__ import annotations

import time
from pathlib import Path

from conftest import cargo_bin
from e2e_support import Children, learner_command
from ros2_support import (
    JsonLines,
    RclpyStatusListener,
    peer_command,
    ros_bridge_command,
    ros_python,
)

DOMAIN_ID = 55
TASK = "point_mass-easy"
MESSAGES = 100
STATES_PER_TRAJECTORY = 25
MAPPING = f"""\
# A robot's joint states as the expert's state (point_mass-easy's observation), each joint
# selected by its name wherever the driver puts it.
[episodes]
states = {STATES_PER_TRAJECTORY}

[[state]]
topic = "/joint_states"
fields = ["position[name=root_x]", "position[name=root_y]",
          "velocity[name=root_x]", "velocity[name=root_y]"]
"""
PARAMS = {
    "status_rate_hz": 4.0,
    "eval_interval_steps": 0,
    "sac.seed": 1,
    "sac.hidden": 32,
    "sac.replay_capacity": 10000,
    "sac.model_buffer_capacity": 10000,
    # Nothing to learn here: the learner acts at random and only collects.
    "sac.learning_starts": 1000000,
    "sac.threads": 1,
}


def test_an_rclpy_joint_state_driver_feeds_the_learner_through_a_mapping(
    tmp_path: Path,
) -> None:
    ros_python()
    learner_bin = cargo_bin("sac_eo_nodes", "learner")
    mapping = tmp_path / "arm.map.toml"
    mapping.write_text(MAPPING)
    children = Children(tmp_path)
    start = children.start
    status = RclpyStatusListener(DOMAIN_ID, tmp_path)
    try:
        learner = start(
            "learner",
            learner_command(
                learner_bin,
                tmp_path / "run",
                DOMAIN_ID,
                {**PARAMS, "expert_live_mapping": mapping},
            ),
        )
        bridge = start("bridge", ros_bridge_command(TASK, DOMAIN_ID, 1, 0))
        driver = start(
            "arm_driver",
            peer_command(
                "joints",
                DOMAIN_ID,
                *("--count", MESSAGES, "--rate", 100),
                *("--malformed-after", MESSAGES // 2),
            ),
        )
        driver_lines = JsonLines(driver)
        driver_lines.wait_for(
            lambda line: "published" in line, 60, "the driver's messages"
        )
        done = status.wait_until(
            lambda s: s.expert_states == MESSAGES and s.dropped_expert_states == 1,
            30,
            f"{MESSAGES} expert states and 1 dropped",
            (learner, bridge),
            shown=(driver,),
        )
        assert done.phase in ("collecting", "training"), done
        # Nothing more arrives: the malformed message made no state, the rest no extra one.
        time.sleep(1.0)
        status.poll()
        last = status.last
        assert last.expert_states == MESSAGES and last.dropped_expert_states == 1, last
        assert learner.stop(timeout_s=60) == 0, learner.text()[-3000:]
        log = learner.text()
        assert (
            "learner: live expert input from /joint_states [sensor_msgs/msg/JointState]"
            in log
        ), log[-3000:]
        warnings = [
            line for line in log.splitlines() if "such samples are dropped" in line
        ]
        assert len(warnings) == 1, warnings
        assert "topic /joint_states, field `position[name=root_y]`" in warnings[0], (
            warnings
        )
        # Every trajectory fitted the agent's state size (none rejected by the core).
        assert "expert trajectory of" not in log, log[-3000:]
    finally:
        children.kill_all()
        status.close()
