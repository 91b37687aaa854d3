"""The rclpy transport's receive loop and the throughput command on it, for real: rclpy on Fast DDS
with the rosidl-built sac_eo_msgs, child processes, loopback only (the transport's Fast DDS
profile pins every socket to 127.0.0.1). Speed is not judged here; what is: a matched, idle
transport's ``wait`` sleeps (it once spun at 100 % of a core, because the subscription's matched
event was never taken and Fast DDS kept the reader's condition triggered), the matched event's
total count reaches ``publishers_seen`` (the bridge's learner-restart signal), a closed transport
leaves no profile variable behind (a second one in the process, as in ``bench`` with several
cases, once took the removed profile for a user's and ran unpinned), and
``python -m sim_bridge bench --transport cyclonedds rclpy`` keeps its output contract.
Domain ids 50-59 belong to the ROS 2 tests.
"""

from __future__ import annotations

import json
import subprocess

import pytest
from e2e_support import child_env
from ros2_support import ros_python

WAIT_DOMAIN_ID = 56
BENCH_DOMAIN_ID = 57

# Run by the ROS Python: one rclpy transport subscribed to the actions; a responder (rclpy, in a
# child process) is their writer, twice in a row. Prints one JSON line of what it measured.
WAIT_PROBE = """
import json, os, subprocess, sys, time
from sim_bridge import msgs
from sim_bridge.bridge import TOPIC_ACTION
from sim_bridge.transport import DdsSettings, Qos, open_transport

domain_id = int(sys.argv[1])


def responder():
    return subprocess.Popen([
        sys.executable, "-m", "sim_bridge", "responder", "--transport", "rclpy",
        "--domain-id", str(domain_id), "--log-level", "WARNING",
    ])


def wait_until(transport, condition, what, timeout_s=60.0):
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise SystemExit(f"timed out after {timeout_s} s waiting for {what}")
        transport.wait(0.05)


result = {}
with open_transport("rclpy", DdsSettings(domain_id=domain_id), "wait_probe") as transport:
    actions = transport.subscription(TOPIC_ACTION, msgs.Action, Qos.STREAM)
    first = responder()
    try:
        # publisher_count, not publishers_seen: that one takes the matched event itself, and the
        # wait must do so (untaken, the event keeps the wait set triggered).
        wait_until(transport, lambda: actions.publisher_count() == 1, "the first writer")
        # Waits of 1 s for 2 s: a status event of the new writer (liveliness, say) may end one
        # early, but an event left untaken would end every one at once, thousands of them.
        wall, cpu = time.monotonic(), time.process_time()
        result["idle_wait_returned"] = False
        result["idle_waits"] = 0
        while time.monotonic() - wall < 2.0:
            result["idle_wait_returned"] |= transport.wait(1.0)
            result["idle_waits"] += 1
        result["idle_wait_cpu_s"] = time.process_time() - cpu
    finally:
        first.terminate()
        first.wait(30)
    wait_until(transport, lambda: actions.publisher_count() == 0, "the first writer to leave")
    second = responder()
    try:
        wait_until(transport, lambda: actions.publisher_count() == 1, "the second writer")
        # The matched event's total count: 2 once the transport has taken the event.
        wait_until(transport, lambda: actions.publishers_seen() == 2, "a total of 2 writers", 10.0)
        result["publishers_seen"] = actions.publishers_seen()
    finally:
        second.terminate()
        second.wait(30)
# The transport put back the environment it pinned Fast DDS with, so the next one pins afresh.
result["profile_variable_after_close"] = os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE")
print(json.dumps(result), flush=True)
"""


@pytest.mark.parametrize("receive", ["waitset", "executor"])
def test_idle_rclpy_wait_sleeps_and_counts_every_writer(receive: str) -> None:
    env = child_env()
    env["SAC_EO_RCLPY_RECEIVE"] = receive
    env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    result = subprocess.run(
        [str(ros_python()), "-c", WAIT_PROBE, str(WAIT_DOMAIN_ID)],
        env=env,
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    measured = json.loads(result.stdout.strip().splitlines()[-1])
    assert measured["idle_wait_returned"] is False, measured
    # Nothing arrives: the waits last their timeout and sleep through it (a busy loop burns about
    # as much CPU as wall time; the Fast DDS threads' own housekeeping is milliseconds).
    assert measured["idle_waits"] <= 4, measured
    assert measured["idle_wait_cpu_s"] < 0.3, measured
    assert measured["publishers_seen"] == 2, measured
    assert measured["profile_variable_after_close"] is None, measured


def test_bench_measures_rclpy_next_to_cyclonedds() -> None:
    result = subprocess.run(
        [
            *(
                str(ros_python()),
                "-m",
                "sim_bridge",
                "bench",
                "--transport",
                "cyclonedds",
                "rclpy",
            ),
            *(
                "--task",
                "point_mass-easy",
                "--num-envs",
                "2",
                "--seconds",
                "1",
                "--json",
            ),
            *("--domain-id", str(BENCH_DOMAIN_ID), "--log-level", "WARNING"),
        ],
        env=child_env(),
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    lines = result.stdout.strip().splitlines()
    assert lines[0].split() == [
        *("transport", "task", "envs", "dds", "steps/s", "raw", "steps/s", "dds/raw")
    ]
    assert [line.split()[:3] for line in lines[1:3]] == [
        ["cyclonedds", "point_mass-easy", "2"],
        ["rclpy", "point_mass-easy", "2"],
    ]
    rows = json.loads(lines[-1])["results"]
    assert [row["transport"] for row in rows] == ["cyclonedds", "rclpy"]
    for row in rows:
        assert row["dds_steps_per_s"] > 0 and row["raw_steps_per_s"] > 0, row
