"""The shipped expert bags (bags/experts/): what bags/experts/README.md promises of each.

rosbags decodes every message as `bag echo` does, each holds 4 episodes of 1001 states, its
EpisodeReturn messages are the returns in its metadata, and its mapping selects the states.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from conftest import REPO_ROOT, cargo_bin
from ruamel.yaml import YAML
from test_bags_support import assert_echo_matches_reference, bag_echo

EXPERTS = REPO_ROOT / "bags" / "experts"
SHIPPED = sorted(p.name for p in EXPERTS.iterdir() if (p / "metadata.yaml").is_file())
EPISODES = 4
STATES_PER_EPISODE = 1001


@pytest.fixture(scope="module")
def bag_bin() -> Path:
    return cargo_bin("bags", "bag")


def custom_data(bag: Path) -> dict[str, str]:
    metadata = YAML(typ="safe").load((bag / "metadata.yaml").read_text())
    return metadata["rosbag2_bagfile_information"]["custom_data"]


def test_every_documented_expert_is_shipped() -> None:
    readme = (EXPERTS / "README.md").read_text()
    assert {
        "walker-stand",
        "walker-walk",
        "point_mass-easy",
        "cartpole-balance",
    } <= set(SHIPPED)
    for name in SHIPPED:
        assert f"`{name}/`" in readme, f"bags/experts/README.md has no row for {name}"


@pytest.mark.parametrize("name", SHIPPED)
def test_rosbags_decodes_what_bag_echo_prints(bag_bin: Path, name: str) -> None:
    messages = assert_echo_matches_reference(bag_bin, EXPERTS / name)
    assert messages == EPISODES * (STATES_PER_EPISODE + 1)


@pytest.mark.parametrize("name", SHIPPED)
def test_returns_and_episodes_are_as_recorded(bag_bin: Path, name: str) -> None:
    bag = EXPERTS / name
    custom = custom_data(bag)
    assert custom["sac_eo.task"] == name
    messages = bag_echo(bag_bin, bag)
    returns = [
        m["msg"]["episode_return"]
        for m in messages
        if m["topic"] == "/expert/episode_return"
    ]
    assert returns == json.loads(custom["sac_eo.expert_returns"])
    states = [m for m in messages if m["topic"] == "/expert/state"]
    names = json.loads(custom["sac_eo.observation_names"])
    for episode in range(EPISODES):
        steps = [m["msg"] for m in states if m["msg"]["episode"] == episode]
        assert [s["step"] for s in steps] == list(range(STATES_PER_EPISODE)), episode
        assert all(len(s["state"]) == len(names) for s in steps), episode


@pytest.mark.parametrize("name", SHIPPED)
def test_mapping_selects_every_state(bag_bin: Path, name: str) -> None:
    result = subprocess.run(
        [
            str(bag_bin),
            "states",
            str(EXPERTS / name),
            "--map",
            str(EXPERTS / f"{name}.map.toml"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert len(lines) == EPISODES * STATES_PER_EPISODE, result.stderr
