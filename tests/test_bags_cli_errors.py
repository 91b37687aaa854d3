"""The `bag` command on bad input: non-zero exit, one line on stderr naming what is wrong."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import REPO_ROOT, cargo_bin

FIXTURES = REPO_ROOT / "bags" / "testdata" / "rosbag2"


@pytest.fixture(scope="module")
def bag_bin() -> Path:
    return cargo_bin("bags", "bag")


def run(bag_bin: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(bag_bin), *args], capture_output=True, text=True, check=False
    )


def error_line(result: subprocess.CompletedProcess) -> str:
    assert result.returncode != 0
    lines = [
        line for line in result.stderr.splitlines() if line.startswith("bag: error:")
    ]
    assert len(lines) == 1, result.stderr
    return lines[0]


def test_truncated_mcap_prints_readable_prefix_then_fails(
    bag_bin: Path, tmp_path: Path
) -> None:
    data = (FIXTURES / "split_wbag" / "wbag_2.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    result = run(bag_bin, "echo", str(cut), "--json")
    line = error_line(result)
    assert "cut.mcap" in line and "byte offset" in line
    printed = [json.loads(x) for x in result.stdout.splitlines()]
    assert printed and all(m["type"] == "std_msgs/msg/String" for m in printed)


def test_missing_storage_file(bag_bin: Path, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    shutil.copytree(FIXTURES / "split_wbag", bag)
    (bag / "wbag_3.mcap").unlink()
    line = error_line(run(bag_bin, "info", str(bag)))
    assert "metadata.yaml" in line and "wbag_3.mcap" in line


@pytest.mark.parametrize("args", [["info"], ["echo", "--json"]])
def test_unreadable_paths(bag_bin: Path, tmp_path: Path, args: list[str]) -> None:
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    assert "bad magic" in error_line(
        run(bag_bin, args[0], str(tmp_path / "junk.mcap"), *args[1:])
    )
    assert "missing" in error_line(
        run(bag_bin, args[0], str(tmp_path / "missing"), *args[1:])
    )


def test_unknown_topic_filter(bag_bin: Path) -> None:
    line = error_line(
        run(bag_bin, "echo", str(FIXTURES / "talker_mcap"), "--topic", "/nope")
    )
    assert "/nope" in line


def test_states_mapping_errors(bag_bin: Path, tmp_path: Path) -> None:
    mapping = tmp_path / "map.toml"
    mapping.write_text('[[state]]\ntopic = "/rosout"\nfields = ["stamp.secs"]\n')
    line = error_line(
        run(bag_bin, "states", str(FIXTURES / "talker_mcap"), "--map", str(mapping))
    )
    assert (
        "/rosout" in line
        and "`secs` does not exist in builtin_interfaces/msg/Time" in line
    )


def test_states_from_a_real_bag(bag_bin: Path, tmp_path: Path) -> None:
    mapping = tmp_path / "map.yaml"
    mapping.write_text(
        "state:\n  - topic: /rosout\n    fields: [stamp.sec, line, level]\n"
    )
    result = run(
        bag_bin, "states", str(FIXTURES / "talker_mcap"), "--map", str(mapping), "--csv"
    )
    assert result.returncode == 0, result.stderr
    rows = result.stdout.splitlines()
    assert (
        rows[0]
        == "episode,step,log_time_ns,/rosout:stamp.sec,/rosout:line,/rosout:level"
    )
    assert len(rows) == 11 and rows[1].endswith(",1585866235,38,20")
    assert "1 episodes, 9 transitions" in result.stderr
