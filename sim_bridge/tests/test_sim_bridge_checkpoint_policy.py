"""The ``checkpoint:`` controller acts like the Rust engine that wrote the checkpoint.

A real checkpoint comes from ``cargo run -p sac_eo --example export_check`` (a small agent,
trained for a few updates), which also prints the engine's own deterministic actions for the same
observations (real walker-stand states): the numpy actor must agree within 1e-5.
"""

import dataclasses
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from bridge_testing import REPO_ROOT, child_env
from rosbags.highlevel import AnyReader

from sim_bridge.checkpoint_policy import CheckpointError, CheckpointPolicy, checkpoint_controller
from sim_bridge.envs import Env
from sim_bridge.experts import make_controller, rollout

TASK = "walker-stand"


def walker_observations(count: int) -> np.ndarray:
    """Reset and random-action states of walker-stand, and a few far outside them."""
    env = Env(TASK, 3)
    rng = np.random.default_rng(0)
    states = [env.reset()]
    while len(states) < count:
        states.append(env.step(rng.uniform(env.spec.action_low, env.spec.action_high)).observation)
    states = np.array(states)
    return np.concatenate([states, 20.0 * states[:3]])


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """(checkpoint dir, observations, the engine's actions for them)."""
    if shutil.which("cargo") is None:
        pytest.skip("no cargo on PATH to build sac_eo's export_check example")
    subprocess.run(
        ["cargo", "build", "--quiet", "-p", "sac_eo", "--example", "export_check"], cwd=REPO_ROOT, check=True
    )
    target = os.environ.get("CARGO_TARGET_DIR", str(REPO_ROOT / "target"))
    example = os.path.join(target, "debug", "examples", "export_check")
    checkpoint = tmp_path_factory.mktemp("export") / "checkpoint"
    observations = walker_observations(40)
    result = subprocess.run(
        [example, "--obs-dim", "24", "--act-dim", "6", "--hidden", "256", "--out", str(checkpoint)],
        input=json.dumps(observations.tolist()),
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    actions = np.array(json.loads(result.stdout)["actions"])
    return checkpoint, observations, actions


def test_numpy_actor_matches_the_engine(exported):
    checkpoint, observations, expected = exported
    policy = CheckpointPolicy(checkpoint)
    assert (policy.obs_dim, policy.act_dim) == (24, 6)
    batch = policy(observations)
    one_by_one = np.array([policy(o) for o in observations])
    assert expected.shape == batch.shape == (len(observations), 6)
    np.testing.assert_allclose(batch, expected, rtol=0, atol=1e-5)
    np.testing.assert_allclose(one_by_one, batch, rtol=0, atol=1e-12)
    # Not a degenerate policy: every action varies with the state, some well into tanh's curve.
    assert np.ptp(expected, axis=0).min() > 1e-3
    assert np.abs(expected).max() > 0.2


def test_controller_scales_to_the_task_bounds(exported):
    checkpoint, observations, expected = exported
    spec = Env(TASK, 0).spec
    low, high = np.linspace(-3.0, 0.0, 6), np.linspace(1.0, 2.0, 6)
    act = checkpoint_controller(dataclasses.replace(spec, action_low=low, action_high=high), checkpoint)
    scaled = np.array([act(o) for o in observations])
    np.testing.assert_allclose(scaled, low + (expected + 1.0) / 2.0 * (high - low), rtol=0, atol=1e-4)
    assert (scaled >= low).all() and (scaled <= high).all()


def test_record_cli_records_the_checkpoint_policy(exported, tmp_path):
    checkpoint, _, _ = exported
    bag = tmp_path / "expert"
    controller = f"checkpoint:{checkpoint}"
    result = subprocess.run(
        [
            *(sys.executable, "-m", "sim_bridge", "record", "--task", TASK, "--controller", controller),
            *("--episodes", "1", "--seed", "100", "--output", str(bag), "--json"),
        ],
        env=child_env(),
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    env = Env(TASK, 100)
    expected_states, expected_return, _ = rollout(env, make_controller(controller, env))
    assert summary["expert_returns"] == [expected_return]
    with AnyReader([bag]) as reader:
        states = [
            reader.deserialize(raw, c.msgtype).state.tolist()
            for c, _, raw in reader.messages()
            if c.topic == "/expert/state"
        ]
    assert states == [s.tolist() for s in expected_states]
    assert len(states) == 1001


def test_checkpoint_for_another_task_is_a_clear_error(exported, tmp_path):
    checkpoint, _, _ = exported
    result = subprocess.run(
        [
            *(sys.executable, "-m", "sim_bridge", "record", "--task", "point_mass-easy"),
            *("--controller", f"checkpoint:{checkpoint}", "--output", str(tmp_path / "bag")),
        ],
        env=child_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode != 0
    assert f"{checkpoint}: the checkpoint's actor maps 24 observations to 6 actions" in result.stderr
    assert "point_mass-easy has 4 and 2" in result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "bag").exists()


def test_broken_checkpoints_name_the_file(exported, tmp_path):
    checkpoint, _, _ = exported
    with pytest.raises(CheckpointError, match=r"missing/state\.json: cannot read"):
        CheckpointPolicy(tmp_path / "missing")

    truncated = tmp_path / "truncated"
    shutil.copytree(checkpoint, truncated)
    weights = truncated / "weights.safetensors"
    weights.write_bytes(weights.read_bytes()[:-100])
    with pytest.raises(CheckpointError, match=r"truncated/weights\.safetensors: tensor .*data_offsets"):
        CheckpointPolicy(truncated)

    resized = tmp_path / "resized"
    shutil.copytree(checkpoint, resized)
    state = json.loads((resized / "state.json").read_text())
    state["config"]["hidden"] = 64
    (resized / "state.json").write_text(json.dumps(state))
    with pytest.raises(CheckpointError, match=r"tensor actor\.w1 has shape \[24, 256\], expected \[24, 64\]"):
        CheckpointPolicy(resized)
