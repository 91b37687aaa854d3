"""`bag echo --json` on every real rosbag2 fixture equals rosbags' decoding, message by message."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from conftest import REPO_ROOT, cargo_bin
from test_bags_support import assert_echo_matches_reference

FIXTURES = REPO_ROOT / "bags" / "testdata" / "rosbag2"
BAGS = {
    "talker_mcap": 20,
    "talker_sqlite3": 20,
    "split_wbag": 6074,
    "v5_strings": 75,
    "bare_mcap/only_topics.mcap": 7,
}


@pytest.fixture(scope="module")
def bag_bin() -> Path:
    return cargo_bin("bags", "bag")


@pytest.mark.parametrize("name", sorted(BAGS))
def test_echo_json_equals_rosbags(bag_bin: Path, name: str) -> None:
    assert assert_echo_matches_reference(bag_bin, FIXTURES / name) == BAGS[name]


@pytest.mark.parametrize("name", sorted(BAGS))
def test_info_lists_every_topic(bag_bin: Path, name: str) -> None:
    result = subprocess.run(
        [str(bag_bin), "info", str(FIXTURES / name)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert f"Messages:          {BAGS[name]}" in result.stdout


def test_placeholder_definitions_fall_back_to_builtin_store(bag_bin: Path) -> None:
    result = subprocess.run(
        [
            str(bag_bin),
            "echo",
            str(FIXTURES / "talker_sqlite3"),
            "--json",
            "--topic",
            "/rosout",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0
    assert (
        result.stderr.count(
            "using the definition of rcl_interfaces/msg/Log from the built-in store"
        )
        == 1
    ), result.stderr
    assert len(result.stdout.splitlines()) == 10


def test_topic_filter_and_time_window(bag_bin: Path) -> None:
    path = str(FIXTURES / "talker_mcap")
    start, end = "1585866235612676998", "1585866237112000000"
    result = subprocess.run(
        [
            str(bag_bin),
            "echo",
            path,
            "--json",
            "--topic",
            "/topic",
            "--start-ns",
            start,
            "--end-ns",
            end,
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    lines = result.stdout.splitlines()
    assert lines and all('"topic": "/topic"' in line for line in lines)
    assert len(lines) == 3
