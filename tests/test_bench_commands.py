"""The README's benchmark commands, each run with a tiny window so that none rots unnoticed.

Debug builds (the numeric crates are optimized in the dev profile too); the figures they print
mean nothing here, only that every command runs and reports what it should.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from conftest import REPO_ROOT, cargo_bin, cargo_example
from ros2_support import ros_python


def last_json(stdout: str):
    return json.loads(stdout.strip().splitlines()[-1])


def test_bag_bench_writes_reads_and_compares_with_rosbags() -> None:
    result = subprocess.run(
        [cargo_bin("bags", "bag_bench"), "--messages", "2000"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "| rosbags | read + decode |" in result.stdout, result.stdout
    assert "ratio read+decode bags/rosbags:" in result.stdout, result.stdout


def test_bench_gemm_runs_as_the_engine_readme_gives_it() -> None:
    """`cargo bench -p nn_engine --bench bench_gemm -- --reps 50`, with a tiny product."""
    result = subprocess.run(
        ["cargo", "bench", "-q", "-p", "nn_engine", "--bench", "bench_gemm", "--"]
        + ["--reps", "2", "--rows", "8", "--width", "16"],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    rows = [
        line for line in result.stdout.splitlines() if line.strip().startswith("8 |")
    ]
    assert any("Portable" in row for row in rows), result.stdout


def test_dds_bench_answers_round_trips() -> None:
    result = subprocess.run(
        [cargo_bin("sac_eo_nodes", "dds_bench"), "--seconds", "1", "--domain-id", "78"],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    table = result.stdout.strip().splitlines()
    assert table[0].startswith("| observation | action | round trips |"), result.stdout
    assert int(table[-1].split("|")[3]) > 0, result.stdout


def test_bench_update_times_both_modes() -> None:
    bench_update = cargo_example("sac_eo", "bench_update")
    tiny = [
        "--ours-only",
        "--batches",
        "32",
        "--iters",
        "3",
        "--warmup",
        "1",
        "--rounds",
        "1",
    ]
    sac = subprocess.run(
        [bench_update, *tiny], capture_output=True, text=True, check=True
    )
    assert last_json(sac.stdout)["batch_32"]["ours_ms"] > 0
    sac_eo = subprocess.run(
        [
            bench_update,
            *tiny,
            "--mode",
            "sac_eo",
            "--model-buffer",
            "500",
            "--episode-length",
            "50",
            "--expert-states",
            "100",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    timing = last_json(sac_eo.stdout)["batch_32"]
    assert all(
        timing[phase] > 0
        for phase in ("update_ms", "act_ms", "trust_ms", "model_epochs_ms")
    ), timing
    assert timing["model_epochs_ms"] + timing["trust_ms"] == pytest.approx(
        timing["trajectory_start_ms"]
    )
    # Per env step: the update and the action plus a trajectory start's share.
    assert timing["ours_ms"] == pytest.approx(
        timing["update_ms"] + timing["act_ms"] + timing["trajectory_start_ms"] / 50
    )


def test_bench_e2e_runs_both_modes_and_transports_from_relative_binary_paths() -> None:
    """As `scripts/bench-e2e` calls it on a fresh clone: binaries relative to the repository;
    the bridge on cyclonedds and on rclpy (the ROS Python) in the same run; D and D^m
    prefilled, a window of one trajectory (1000 steps of point_mass)."""
    ros = ros_python()
    learner = os.path.relpath(cargo_bin("sac_eo_nodes", "learner"), REPO_ROOT)
    bench_update = os.path.relpath(cargo_example("sac_eo", "bench_update"), REPO_ROOT)
    result = subprocess.run(
        [
            sys.executable,
            "tests/bench/bench_e2e.py",
            *("--learner", learner, "--bench-update", bench_update),
            *(
                "--task",
                "point_mass-easy",
                "--num-envs",
                "1",
                "--batch",
                "32",
            ),
            *(
                "--model-buffer",
                "300",
                "--prefill-envs",
                "2",
                "--window-trajectories",
                "1",
            ),
            *("--learning-starts", "200", "--warmup-steps", "20", "--no-sb3", "--json"),
            *("--transports", "cyclonedds", "rclpy", "--ros-python", str(ros)),
        ],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    rows = last_json(result.stdout)
    cases = sorted((row["mode"], row["transport"]) for row in rows)
    assert cases == [
        ("sac", "cyclonedds"),
        ("sac", "rclpy"),
        ("sac_eo", "cyclonedds"),
        ("sac_eo", "rclpy"),
    ], rows
    assert all(row["steps_per_s"] > 0 and row["bound"] > 0 for row in rows), rows
    # Each mode's bound is its own: SAC-EO's update and model training cost more than SAC's.
    bounds = {row["mode"]: row["bound"] for row in rows}
    assert bounds["sac_eo"] < bounds["sac"], rows
    assert "SAC-EO / SAC end to end" in result.stdout
    assert "rclpy / cyclonedds end to end" in result.stdout
    # The prefilled buffers reached the resumed learners, and SAC-EO's profile was printed.
    assert "prefilled with 300 env steps" in result.stdout
    assert result.stdout.count("One SAC-EO trajectory, point_mass-easy N=1") == 2
    updates_per_step = [float(row["note"].split(", ")[1].split()[0]) for row in rows]
    assert all(ratio > 0.9 for ratio in updates_per_step), rows


def test_bench_e2e_names_a_missing_ros_python() -> None:
    result = subprocess.run(
        [
            sys.executable,
            "tests/bench/bench_e2e.py",
            *("--learner", "learner", "--bench-update", "bench_update"),
            *("--transports", "rclpy", "--ros-python", "no-such-venv/bin/python"),
        ],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 2, result.stdout + result.stderr
    assert (
        "no ROS Python at" in result.stderr
        and "no-such-venv/bin/python" in result.stderr
    )
    assert "scripts/setup-ros-venv" in result.stderr
