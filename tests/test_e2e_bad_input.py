"""Bad expert input end to end (the Rust tests cover bad transitions and a bag + mapping of the
wrong size): a shipped expert bag of another task replayed live on /expert/state, whose states
have 5 values where the bridge's point_mass-easy observation has 4, is rejected with a message
naming the sizes; the learner keeps training, and the right task's bag replayed next is taken.

Domain ids 30-39 belong to the end-to-end tests.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import cargo_bin
from e2e_support import (
    EXPERTS_DIR,
    Child,
    StatusListener,
    bridge_command,
    learner_command,
)

DOMAIN_ID = 31
PARAMS = {
    "status_rate_hz": 4.0,
    "expert_topic": "true",
    "eval_interval_steps": 0,
    "sac.hidden": 32,
    "sac.batch_size": 32,
    "sac.expert_batch_size": 32,
    "sac.model_batch_size": 32,
    "sac.model_epochs": 1,
    "sac.replay_capacity": 10000,
    "sac.model_buffer_capacity": 10000,
    "sac.learning_starts": 200,
    "sac.threads": 1,
}


@pytest.fixture(scope="module")
def binaries() -> dict[str, Path]:
    return {name: cargo_bin("sac_eo_nodes", name) for name in ("learner", "bag_replay")}


def test_live_expert_states_of_the_wrong_size_are_rejected(
    binaries, tmp_path: Path
) -> None:
    status = StatusListener(DOMAIN_ID)
    children: list[Child] = []

    def start(name: str, command: list) -> Child:
        child = Child(name, command, tmp_path)
        children.append(child)
        return child

    def replay(task: str) -> None:
        child = start(
            f"replay-{task}",
            [
                binaries["bag_replay"],
                EXPERTS_DIR / task,
                *(
                    "--as-fast-as-possible",
                    "--topics",
                    "/expert/state",
                    "--domain-id",
                    DOMAIN_ID,
                ),
            ],
        )
        child.process.wait(timeout=60)
        assert child.process.returncode == 0, child.text()
        assert "published 4004 messages on 1 topics" in child.text(), child.text()

    try:
        learner = start(
            "learner",
            learner_command(binaries["learner"], tmp_path / "run", DOMAIN_ID, PARAMS),
        )
        bridge = start("bridge", bridge_command("point_mass-easy", DOMAIN_ID, 1, 0))
        status.wait_until(
            lambda s: s.phase == "training", 90, "training", (learner, bridge)
        )

        replay("cartpole-balance")
        rejected = status.wait_until(
            lambda s: True, 10, "a status after the replay", (learner, bridge)
        )
        moved_on = status.wait_until(
            lambda s: s.env_steps >= rejected.env_steps + 100,
            60,
            "100 more env steps",
            (learner, bridge),
        )
        assert moved_on.expert_states == 0, moved_on
        assert moved_on.dropped_expert_states == 4004, moved_on
        log = learner.text()
        assert log.count("state 0 has 5 values, the observation has 4") == 4, log[
            -4000:
        ]
        assert log.count("from /expert/state expert episode") == 4, log[-4000:]

        replay("point_mass-easy")
        status.wait_until(
            lambda s: s.expert_states == 4004 and s.eps_k > 0,
            60,
            "the point_mass-easy expert states in D^e",
            (learner, bridge),
        )
        assert bridge.stop(timeout_s=30) == 0, bridge.text()
        assert learner.stop() == 0, learner.text()
    finally:
        for child in children:
            child.kill()
        status.close()
