"""A real ROS 2 graph: the MuJoCo bridge as an rclpy node (Fast DDS, rmw_fastrtps_cpp), the Rust
learner (ros2-client on RustDDS), bag_replay (RustDDS) feeding the shipped expert bag on
/expert/state, and /learner/status read by an rclpy subscriber written as a ROS user writes one
(tests/ros2_peer.py status). Real processes, loopback only.

One run, in phases, each ending as soon as its condition holds:
1. D^e from the replayed bag; the learner trains on the rclpy bridge's steps, nothing dropped;
2. the rclpy bridge is SIGKILLed: env_steps stop; a new rclpy bridge is served;
3. SIGTERM: exit 0 and a checkpoint; `learner --resume RUN_DIR` continues the counters with the
   same rclpy bridge.

Also: `--transport auto` picks rclpy where rclpy and sac_eo_msgs import, cyclonedds where not.

The ROS Python comes from scripts/setup-ros-venv (tests/ros2_support.py). Domain ids 50-59
belong to the ROS 2 tests.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import pytest
from conftest import cargo_bin
from e2e_support import EXPERTS_DIR, Child, Children, bridge_command, learner_command
from ros2_support import RclpyStatusListener, ros_bridge_command, ros_python

DOMAIN_ID = 50
AUTO_DOMAIN_ID = 51
TASK = "cartpole-swingup"
NUM_ENVS = 2
PARAMS = {
    "status_rate_hz": 4.0,
    "expert_topic": "true",
    "eval_interval_steps": 0,
    "sac.seed": 1,
    "sac.hidden": 64,
    "sac.batch_size": 64,
    "sac.expert_batch_size": 64,
    "sac.model_batch_size": 64,
    "sac.model_epochs": 2,
    "sac.replay_capacity": 20000,
    "sac.model_buffer_capacity": 20000,
    "sac.learning_starts": 500,
    "sac.random_steps": 500,
    "sac.threads": 1,
}
EXPERT_STATES = 4 * 1001


@pytest.fixture(scope="module")
def binaries() -> dict[str, Path]:
    return {name: cargo_bin("sac_eo_nodes", name) for name in ("learner", "bag_replay")}


def test_rclpy_bridge_trains_the_rust_learner_survives_a_kill_and_resumes(
    binaries, tmp_path: Path
) -> None:
    ros_python()
    run_dir = tmp_path / "run"
    started = time.monotonic()

    def note(what: str) -> None:
        print(f"{time.monotonic() - started:6.1f} s  {what}")

    children = Children(tmp_path)
    start = children.start

    status = RclpyStatusListener(DOMAIN_ID, tmp_path)
    try:
        learner = start(
            "learner", learner_command(binaries["learner"], run_dir, DOMAIN_ID, PARAMS)
        )
        replay = start(
            "bag_replay",
            [
                binaries["bag_replay"],
                EXPERTS_DIR / TASK,
                *(
                    "--as-fast-as-possible",
                    "--topics",
                    "/expert/state",
                    "--domain-id",
                    DOMAIN_ID,
                ),
            ],
        )
        bridge = start("bridge-1", ros_bridge_command(TASK, DOMAIN_ID, NUM_ENVS, 0))

        # 1. D^e from the live topic, then training on the rclpy bridge's steps.
        first = status.wait_until(
            lambda s: True, 60, "a first status over rclpy", (learner,)
        )
        note(f"first status over rclpy: phase {first.phase}")
        status.wait_until(
            lambda s: s.expert_states == EXPERT_STATES,
            60,
            f"{EXPERT_STATES} expert states",
            (learner,),
            shown=(replay,),
        )
        assert replay.stop(timeout_s=30) == 0, replay.text()
        training = status.wait_until(
            lambda s: s.phase == "training" and s.updates > 0 and s.env_steps >= 1000,
            120,
            "training past 1000 env steps on the rclpy bridge",
            (learner, bridge),
        )
        assert "on rclpy domain" in bridge.text(), bridge.text()
        assert math.isfinite(training.critic_loss) and math.isfinite(
            training.actor_loss
        ), training
        assert training.env_steps_per_s > 0 and training.updates_per_s > 0, training
        # Every input the rclpy bridge sent was well-formed and in order.
        assert (
            training.dropped_wrong_size
            == training.dropped_non_finite
            == training.dropped_unknown_env
            == training.dropped_out_of_order
            == training.dropped_expert_states
            == 0
        ), training
        note(
            f"training at env step {training.env_steps} ({training.env_steps_per_s:.0f} env steps/s)"
        )

        # 2. The bridge dies without a word; a new rclpy bridge is served.
        bridge.process.kill()
        bridge.process.wait()
        time.sleep(1.0)
        stalled = status.wait_until(
            lambda s: True, 10, "a status after the kill", (learner,)
        )
        time.sleep(2.0)
        after_wait = status.wait_until(
            lambda s: True, 10, "a status 2 s after the kill", (learner,)
        )
        assert after_wait.env_steps == stalled.env_steps, (stalled, after_wait)
        bridge = start("bridge-2", ros_bridge_command(TASK, DOMAIN_ID, NUM_ENVS, 50))
        served = status.wait_until(
            lambda s: s.env_steps >= stalled.env_steps + 200,
            60,
            "200 env steps from the new rclpy bridge",
            (learner, bridge),
        )
        assert (
            served.dropped_wrong_size
            == served.dropped_non_finite
            == served.dropped_unknown_env
            == 0
        ), served
        note(f"bridge killed at env step {stalled.env_steps}; the new one is served")

        # 3. SIGTERM: a checkpoint; --resume continues from it with the same bridge.
        assert learner.stop() == 0, learner.text()
        final = json.loads(learner.text().strip().splitlines()[-1])["msg"]
        saved_steps = int(final["env_steps"])
        status.received.clear()
        learner = start(
            "learner-resumed",
            learner_command(binaries["learner"], run_dir, DOMAIN_ID, {}, resume=True),
        )
        status.wait_until(
            lambda s: s.env_steps >= saved_steps + 200 and s.phase == "training",
            60,
            "200 more env steps after the resume",
            (learner, bridge),
        )
        assert f"resumed after {saved_steps} steps" in learner.text(), learner.text()
        note(f"resumed from env step {saved_steps}")
        assert learner.stop() == 0, learner.text()
        assert bridge.stop(timeout_s=30) == 0, bridge.text()
        summary = json.loads(bridge.text().strip().splitlines()[-1])
        assert summary["steps"] > 0 and summary["rejected_non_finite"] == 0, summary
        note(f"bridge-2 summary: {summary}")
    finally:
        children.kill_all()
        status.close()


@pytest.mark.parametrize("python", ["ros", "plain"])
def test_transport_auto_picks_rclpy_where_it_imports(
    python: str, tmp_path: Path
) -> None:
    """`--transport auto` (the default): rclpy in the ROS Python, cyclonedds in the test venv."""
    if python == "ros":
        command = [ros_python(), *bridge_command(TASK, AUTO_DOMAIN_ID)[1:]]
        expected = "on rclpy domain"
    else:
        command = [sys.executable, *bridge_command(TASK, AUTO_DOMAIN_ID)[1:]]
        expected = "on cyclonedds domain"
    command = [part if part != "WARNING" else "INFO" for part in command]
    bridge = Child(f"bridge-auto-{python}", command, tmp_path)
    try:
        deadline = time.monotonic() + 60
        while (
            "domain" not in bridge.text()
            and bridge.alive()
            and time.monotonic() < deadline
        ):
            time.sleep(0.1)
        assert expected in bridge.text(), bridge.text()
        assert bridge.stop(timeout_s=30) == 0, bridge.text()
    finally:
        bridge.kill()
