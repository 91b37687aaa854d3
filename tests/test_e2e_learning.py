"""The whole suite end to end, real processes over real DDS on loopback: the MuJoCo bridge
(cyclonedds), the Rust learner (ros2-client on RustDDS) and bag_replay feeding a shipped expert bag
live on /expert/state, watched by an independent /learner/status subscriber (cyclonedds, Python).

One run, in phases, each ending as soon as its condition holds:
1. the learner collects D^e from the replayed bag and starts training on the bridge's envs;
2. the bridge is SIGKILLed mid-run: the learner stays up and its env_steps stop; a new bridge
   (new participant, new bridge id, same env ids) appears and env_steps grow again;
3. the learner's episode returns beat a random policy's, measured here on the same task;
4. SIGTERM: exit 0 and a checkpoint; `learner --resume RUN_DIR` continues the counters.

Domain ids 30-39 belong to these tests.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import pytest
from conftest import cargo_bin
from e2e_support import (
    EXPERTS_DIR,
    Child,
    StatusListener,
    bridge_command,
    learner_command,
    random_policy_returns,
)

DOMAIN_ID = 30
TASK = "cartpole-swingup"
NUM_ENVS = 2
# Small networks and batches so that a debug build trains a few thousand steps in a minute.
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
EXPERT_STATES = (
    4 * 1001
)  # the shipped bag: 4 episodes of 1000 steps, reset state included
# Uniform random actions on cartpole-swingup score 13-79 over these (seeded, so fixed) episodes;
# zero actions score 0 and N(0, 0.3) actions about 5-13, so nothing untrained comes near.
RANDOM_EPISODES = 5
# A learned episode must beat the best random episode by this factor (about 250 steps after
# 10k steps here; the shipped expert scores 860).
IMPROVEMENT = 2.5


@pytest.fixture(scope="module")
def binaries() -> dict[str, Path]:
    return {name: cargo_bin("sac_eo_nodes", name) for name in ("learner", "bag_replay")}


def test_learner_trains_survives_a_bridge_kill_and_resumes(
    binaries, tmp_path: Path
) -> None:
    random_returns = random_policy_returns(TASK, RANDOM_EPISODES, seed=100)
    threshold = IMPROVEMENT * max(random_returns)
    print(
        f"random policy on {TASK}: returns {[round(r, 1) for r in random_returns]}, threshold {threshold:.1f}"
    )

    run_dir = tmp_path / "run"
    started = time.monotonic()

    def note(what: str) -> None:
        print(f"{time.monotonic() - started:6.1f} s  {what}")

    status = StatusListener(DOMAIN_ID)
    children: list[Child] = []

    def start(name: str, command: list) -> Child:
        child = Child(name, command, tmp_path)
        children.append(child)
        return child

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
        bridge = start("bridge-1", bridge_command(TASK, DOMAIN_ID, NUM_ENVS, 0))

        # 1. D^e from the live topic, then training on the bridge's steps.
        first = status.wait_until(lambda s: True, 60, "a first status", (learner,))
        assert first.phase in {"waiting_for_spec", "collecting"}, first
        expert = status.wait_until(
            lambda s: s.expert_states == EXPERT_STATES,
            60,
            f"{EXPERT_STATES} expert states",
            (learner,),
            shown=(replay,),
        )
        note(f"{EXPERT_STATES} expert states in D^e at env step {expert.env_steps}")
        assert replay.stop(timeout_s=30) == 0, replay.text()
        assert "published 4004 messages on 1 topics" in replay.text(), replay.text()
        training = status.wait_until(
            lambda s: s.phase == "training" and s.updates > 0 and s.env_steps >= 1000,
            90,
            "training past 1000 env steps",
            (learner, bridge),
        )
        assert training.updates <= training.env_steps, training
        assert math.isfinite(training.critic_loss) and math.isfinite(
            training.actor_loss
        ), training
        # eps_k is set when a trajectory begins: 0 for one that began before D^e was filled.
        assert 0.0 <= training.eps_k <= 1.0 and training.delta_max >= 0.0, training
        assert training.env_steps_per_s > 0 and training.updates_per_s > 0, training
        assert training.episodes >= 0 and training.alpha > 0, training
        note(f"training at env step {training.env_steps}, eps_k {training.eps_k:.3f}")

        # 2. The bridge dies without a word; the learner waits, a new bridge is served.
        bridge.process.kill()
        bridge.process.wait()
        time.sleep(1.0)  # actions and transitions in flight land
        stalled = status.wait_until(
            lambda s: True, 10, "a status after the kill", (learner,)
        )
        time.sleep(2.0)
        after_wait = status.wait_until(
            lambda s: True, 10, "a status 2 s after the kill", (learner,)
        )
        assert after_wait.env_steps == stalled.env_steps, (stalled, after_wait)
        assert learner.alive()
        note(f"bridge killed; env_steps stay at {stalled.env_steps}")
        bridge = start("bridge-2", bridge_command(TASK, DOMAIN_ID, NUM_ENVS, 50))
        status.wait_until(
            lambda s: s.env_steps >= stalled.env_steps + 200,
            60,
            "200 env steps from the new bridge",
            (learner, bridge),
        )

        note("the new bridge is served")

        # 3. Better than random: an episode's return after learning.
        learned = status.wait_until(
            lambda s: s.env_steps > 2000 and s.last_episode_return > threshold,
            150,
            f"an episode return above {threshold:.1f} ({IMPROVEMENT} x the best random episode)",
            (learner, bridge),
        )
        note(
            f"episode return {learned.last_episode_return:.1f} at env step {learned.env_steps}"
        )
        # These trajectories began with D^e filled: the expert term is on.
        assert 0.0 < learned.eps_k <= 1.0, learned
        # A bridge's first Observations may overtake its EnvSpec (topics are not ordered): the
        # learner holds them until the spec arrives, so nothing is dropped.
        assert (
            learned.dropped_wrong_size
            == learned.dropped_non_finite
            == learned.dropped_unknown_env
            == 0
        ), learned

        # 4. SIGTERM: a checkpoint; --resume continues from it.
        assert learner.stop() == 0, learner.text()
        final = json.loads(learner.text().strip().splitlines()[-1])["msg"]
        assert final["phase"] == "stopped"
        saved_steps = int(final["env_steps"])
        assert saved_steps >= learned.env_steps
        for name in ("weights.safetensors", "optimizer.safetensors", "state.json"):
            assert (run_dir / "checkpoint" / name).is_file(), name
        status.received.clear()
        learner = start(
            "learner-resumed",
            learner_command(binaries["learner"], run_dir, DOMAIN_ID, {}, resume=True),
        )
        resumed = status.wait_until(
            lambda s: s.phase != "waiting_for_spec",
            60,
            "the resumed learner",
            (learner,),
        )
        assert resumed.env_steps >= saved_steps, (saved_steps, resumed)
        status.wait_until(
            lambda s: s.env_steps >= saved_steps + 200 and s.phase == "training",
            60,
            "200 more env steps after the resume",
            (learner, bridge),
        )
        assert f"resumed after {saved_steps} steps" in learner.text(), learner.text()
        note(f"resumed from env step {saved_steps}, continued past {saved_steps + 200}")
        assert learner.stop() == 0, learner.text()
        # After its learner left (two of them, without a word): the bridge still stops cleanly.
        assert bridge.stop(timeout_s=30) == 0, bridge.text()
        note("learner and bridge stopped")
        assert (run_dir / "status.1").is_dir()
        rows = (run_dir / "metrics.csv").read_text().splitlines()
        assert sum(row.startswith("header.") for row in rows) == 1, (
            "one CSV header across the resume"
        )
    finally:
        for child in children:
            child.kill()
        status.close()
