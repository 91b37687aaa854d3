"""Wire test against the Rust side: the bridge and sac_eo_nodes' wire_peer (ros2-client on RustDDS).

Both sides print what they sent and received as JSON lines; the values must be equal both ways,
the actions the bridge applied must be the peer's probe formula, and a local replay of the same
env must reproduce every observation the bridge published.
"""

import json
import math
import subprocess

import numpy as np
import pytest
from bridge_testing import BridgeProcess, rust_binary

from sim_bridge.bridge import seed_of
from sim_bridge.envs import Env

DOMAIN_ID = 16
TASK = "walker-walk"
SEED = 5
FIRST_ENV_ID = 3
NUM_ENVS = 2
TRANSITIONS = 40


@pytest.fixture(scope="module")
def wire_peer():
    """The wire_peer binary (SAC_EO_WIRE_PEER, else built now); skipped, saying why, if it does not build."""
    path, why_not = rust_binary("sac_eo_nodes", "wire_peer", "SAC_EO_WIRE_PEER")
    if path is None:
        print(why_not)
        pytest.skip(why_not)
    return path


def probe(low: float, high: float, index: int, env_id: int, step: int) -> float:
    return low + (high - low) * (0.5 + 0.4 * math.sin(0.37 * step + 1.3 * index + env_id))


def key(topic: str, msg: dict) -> tuple:
    return (topic, msg.get("env_id"), msg.get("episode"), msg.get("step"))


def test_bridge_and_rust_peer_exchange_exact_values(wire_peer):
    bridge = BridgeProcess(
        *("--task", TASK, "--num-envs", str(NUM_ENVS), "--seed", str(SEED)),
        *("--first-env-id", str(FIRST_ENV_ID), "--domain-id", str(DOMAIN_ID), "--echo"),
    )
    try:
        peer = subprocess.run(
            [
                wire_peer,
                "--transitions",
                str(TRANSITIONS),
                "--domain-id",
                str(DOMAIN_ID),
                "--timeout-s",
                "60",
            ],
            capture_output=True,
            text=True,
            timeout=90,
        )
        assert peer.returncode == 0, f"wire_peer failed:\n{peer.stderr}"
        bridge.stop()
    finally:
        bridge.kill()

    bridge_lines = [json.loads(line) for line in bridge.stdout.splitlines()]
    summary = bridge_lines.pop()
    peer_lines = [json.loads(line) for line in peer.stdout.splitlines()]

    # Bridge -> peer: everything the peer received is exactly what the bridge published.
    # A list per key: an Observation is published again when a learner (re)appears.
    sent_by_bridge: dict[tuple, list] = {}
    for line in bridge_lines:
        if "sent" in line:
            sent_by_bridge.setdefault(key(line["topic"], line["sent"]), []).append(line["sent"])
    received_by_peer = [line for line in peer_lines if "msg" in line]
    assert received_by_peer[0]["topic"] == "/sac_eo/env_spec"
    spec = received_by_peer[0]["msg"]
    assert sent_by_bridge[("/sac_eo/env_spec", None, None, None)] == [spec]
    assert (spec["task"], spec["first_env_id"], spec["num_envs"], spec["seed"]) == (TASK, 3, 2, 5)
    for line in received_by_peer:
        assert line["msg"] in sent_by_bridge[key(line["topic"], line["msg"])], line["topic"]
    transitions = [line["msg"] for line in received_by_peer if line["topic"] == "/sac_eo/transition"]
    assert len(transitions) == TRANSITIONS
    assert {t["env_id"] for t in transitions} == {3, 4}

    # Peer -> bridge: every action the peer sent arrived with the same values and was accepted.
    received_by_bridge = {
        key("/sac_eo/action", line["msg"]): line for line in bridge_lines if line["topic"] == "/sac_eo/action"
    }
    sent_by_peer = [line["sent"] for line in peer_lines if "sent" in line]
    assert len(sent_by_peer) >= TRANSITIONS
    for action in sent_by_peer:
        got = received_by_bridge[key("/sac_eo/action", action)]
        assert got["msg"] == action and got["accepted"]

    # The bridge applied exactly the probe formula, and the simulator agrees with a local replay.
    low, high = spec["action_low"], spec["action_high"]
    for env_id in (3, 4):
        steps = sorted((t for t in transitions if t["env_id"] == env_id), key=lambda t: t["step"])
        assert [t["step"] for t in steps] == list(range(len(steps)))
        env = Env(TASK, seed_of(SEED, env_id))
        observation = env.reset()
        for first in sent_by_bridge[("/sac_eo/observation", env_id, 0, None)]:
            assert first["observation"] == observation.tolist()
        for t in steps:
            expected_action = [
                probe(lo, hi, i, env_id, t["step"]) for i, (lo, hi) in enumerate(zip(low, high, strict=True))
            ]
            assert t["action"] == expected_action
            assert t["observation"] == observation.tolist()
            observation = env.step(np.array(expected_action)).observation
            assert t["next_observation"] == observation.tolist()
            assert not (t["terminal"] or t["truncated"] or t["fallback_action"])
    assert all(summary[k] == 0 for k in summary if k.startswith("rejected_")), summary
    assert summary["timeouts"] == 0
