"""The learning benchmark's harness (tests/bench/learning_benchmark.py) for real: bridge and
learner processes over DDS on loopback, short runs. It checks the results CSV, that a stopped
benchmark resumes its runs from their checkpoints and evaluation rounds without losing or
repeating a row, that done runs are skipped, and that bad arguments are refused by name.

Domain ids 34-35 belong to these tests.
"""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import REPO_ROOT, cargo_bin

HARNESS = REPO_ROOT / "tests" / "bench" / "learning_benchmark.py"
TASK = "cartpole-balance"
# Small networks so that the debug learner updates quickly; updates start at step 300.
SMALL = [
    "-p",
    "sac.hidden:=32",
    "-p",
    "sac.expert_batch_size:=32",
    "-p",
    "sac.model_batch_size:=64",
    "-p",
    "sac.model_epochs:=1",
    "-p",
    "sac.learning_starts:=300",
    "-p",
    "sac.replay_capacity:=10000",
    "-p",
    "sac.model_buffer_capacity:=10000",
]


def harness(tmp_path: Path, learner: Path, *args: str) -> list[str]:
    return [
        sys.executable,
        str(HARNESS),
        TASK,
        "--runs",
        str(tmp_path / "runs"),
        "--results",
        str(tmp_path / "results"),
        "--learner",
        str(learner),
        "--first-domain",
        "34",
        "--batch-size",
        "32",
        "--no-report",
        *SMALL,
        *args,
    ]


def rows(tmp_path: Path) -> list[dict[str, str]]:
    with (tmp_path / "results" / f"{TASK}.csv").open(newline="") as file:
        return list(csv.DictReader(file))


@pytest.fixture(scope="module")
def learner() -> Path:
    return cargo_bin("sac_eo_nodes", "learner")


def test_runs_append_their_evaluations_and_resume_after_a_stop(
    tmp_path: Path, learner: Path
) -> None:
    command = harness(
        tmp_path,
        learner,
        "--algos",
        "sac_eo,sac",
        "--seeds",
        "3",
        "--steps",
        "3000",
        "--eval-interval",
        "1000",
        "--eval-episodes",
        "2",
        "--jobs",
        "2",
    )
    first = subprocess.Popen(command, cwd=REPO_ROOT, stdout=subprocess.PIPE, text=True)
    sac_eo_evaluations = (
        tmp_path / "runs" / TASK / "sac_eo-s3" / "learner" / "evals.csv"
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if (
            sac_eo_evaluations.is_file()
            and len(sac_eo_evaluations.read_text().splitlines()) >= 2
        ):
            break
        assert first.poll() is None, first.communicate()[0]
        time.sleep(0.2)
    else:
        pytest.fail("no evaluation round within 120 s")
    first.send_signal(signal.SIGINT)
    out, _ = first.communicate(timeout=120)
    assert first.returncode == 130, out
    assert "stopped after" in out and "(resumable)" in out, out
    assert not (tmp_path / "results" / f"{TASK}.csv").exists(), out
    assert (sac_eo_evaluations.parent / "checkpoint" / "state.json").is_file()

    second = subprocess.run(
        command, check=False, cwd=REPO_ROOT, capture_output=True, text=True, timeout=300
    )
    assert second.returncode == 0, second.stdout + second.stderr
    assert second.stdout.count("resuming") == 2, second.stdout
    results = rows(tmp_path)
    for algo in ("sac_eo", "sac"):
        mine = [row for row in results if row["algo"] == algo]
        assert [int(row["step"]) for row in mine] == [1000, 2000, 3000], results
        for row in mine:
            assert row["task"] == TASK and row["seed"] == "3"
            assert row["eval_episodes"] == "2"
            assert 0.0 <= float(row["eval_return"]) <= 1000.0
            assert float(row["expert_return"]) == pytest.approx(999.9, abs=0.1)
        assert (tmp_path / "runs" / TASK / f"{algo}-s3" / "done").is_file()
    # The resumed learner keeps D^e from its checkpoint instead of reading the bag a second time.
    sac_eo_learner = sac_eo_evaluations.parent
    assert (
        "expert_bag is not read again"
        in (sac_eo_learner.parent / "learner.log").read_text()
    )
    with (sac_eo_learner / "metrics.csv").open(newline="") as file:
        assert list(csv.DictReader(file))[-1]["expert_states"] == str(4 * 1001)
    sac_eo_rows = [row for row in results if row["algo"] == "sac_eo"]
    # eps_k is 0 while the learner has no data of its own to judge its models by (its first
    # trajectory), then the trust of the median expert state.
    assert all(0.0 <= float(row["eps_k"]) <= 1.0 for row in sac_eo_rows), sac_eo_rows
    assert float(sac_eo_rows[-1]["eps_k"]) > 0.0, sac_eo_rows
    # The default rule's own beta is the learner's, not the harness's to record.
    assert all(row["beta"] == "" for row in sac_eo_rows), sac_eo_rows
    # The small networks' parameters are configuration: every row records them, sorted.
    small = " ".join(sorted(part.replace(":=", "=") for part in SMALL if part != "-p"))
    assert all(row["sac_overrides"] == small for row in results), results

    third = subprocess.run(
        command, check=False, cwd=REPO_ROOT, capture_output=True, text=True, timeout=60
    )
    assert third.returncode == 0, third.stdout + third.stderr
    assert third.stdout.count("done earlier, skipped") == 2, third.stdout
    assert rows(tmp_path) == results


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--algos", "sac,ppo"], "unknown algo 'ppo'"),
        (["--algos", "fixed_eps_lots"], "'lots' is not a number"),
        (["--algos", "fixed_eps_1.5"], "eps 1.5 is not in [0, 1]"),
        (["--seeds", "0,one"], "--seeds '0,one'"),
        (["--param", "sac.hidden=64"], "'sac.hidden=64' is not NAME:=VALUE"),
    ],
)
def test_bad_arguments_are_refused_by_name(
    tmp_path: Path, learner: Path, args: list[str], named: str
) -> None:
    result = subprocess.run(
        harness(tmp_path, learner, *args),
        check=False,
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode != 0
    assert named in result.stderr, result.stderr
    assert not (tmp_path / "runs").exists()


def test_a_task_without_an_expert_bag_is_refused(tmp_path: Path, learner: Path) -> None:
    command = harness(tmp_path, learner)
    command[2] = "hopper-hop"
    result = subprocess.run(
        command, check=False, cwd=REPO_ROOT, capture_output=True, text=True
    )
    assert result.returncode != 0
    assert "no expert bag" in result.stderr and "hopper-hop" in result.stderr, (
        result.stderr
    )


def test_a_stalled_pair_is_restarted_from_its_checkpoint(
    tmp_path: Path, learner: Path
) -> None:
    # A bridge that stops answering (SIGSTOP: the learner sees no step) stands for the pair
    # that lost each other after a machine pause.
    command = harness(
        tmp_path,
        learner,
        "--algos",
        "sac",
        "--seeds",
        "4",
        "--steps",
        "3000",
        "--eval-interval",
        "1000",
        "--eval-episodes",
        "1",
        "--stall-seconds",
        "6",
    )
    run = subprocess.Popen(command, cwd=REPO_ROOT, stdout=subprocess.PIPE, text=True)
    evaluations = tmp_path / "runs" / TASK / "sac-s4" / "learner" / "evals.csv"
    deadline = time.monotonic() + 120
    while not (
        evaluations.is_file() and len(evaluations.read_text().splitlines()) >= 2
    ):
        assert time.monotonic() < deadline, "no evaluation round within 120 s"
        assert run.poll() is None, run.communicate()[0]
        time.sleep(0.2)
    bridges = subprocess.run(
        ["pgrep", "-f", "sim_bridge --task cartpole-balance --seed 4 --domain-id 34"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split()
    assert len(bridges) == 1, bridges
    subprocess.run(["kill", "-STOP", bridges[0]], check=True)
    out, _ = run.communicate(timeout=240)
    assert run.returncode == 0, out
    assert "no progress for 6 s: restarting" in out, out
    assert out.count("resuming") == 1, out
    assert [int(row["step"]) for row in rows(tmp_path)] == [1000, 2000, 3000], out
