"""The results report on synthetic CSVs: thresholds, NA, partial seeds, mean ± std, PNG, errors."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import report
from report import (
    ReportError,
    final_return,
    mean_curve,
    read_results,
    steps_to,
    write_report,
)

EXPERT = 1000.0
COLUMNS = [
    "task",
    "algo",
    "seed",
    "step",
    "eval_return",
    "expert_return",
    "eval_std",
    "eps_k",
]


def ramp(
    reach_95_at: int | None, last: int = 60_000, start: float = 100.0
) -> dict[int, float]:
    """An eval curve every 5K steps rising linearly to 960 at `reach_95_at` (never: to 900)."""
    steps = range(5_000, last + 1, 5_000)
    top, at = (960.0, reach_95_at) if reach_95_at else (900.0, last)
    return {s: start + (top - start) * min(1.0, s / at) for s in steps}


def write_csv(
    path: Path, task: str, curves: dict[str, dict[int, dict[int, float]]]
) -> Path:
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(COLUMNS)
        for algo, seeds in curves.items():
            for seed, curve in seeds.items():
                for step, value in curve.items():
                    writer.writerow(
                        [task, algo, seed, step, repr(value), EXPERT, 12.5, 0.3]
                    )
    return path


@pytest.fixture
def toy_curves():
    return {
        "sac": {s: ramp(50_000) for s in range(3)},
        "sac_eo": {0: ramp(15_000), 1: ramp(20_000), 2: ramp(25_000)},
        # Seed 2 never reaches 95%; it passes 75% (750) at 48_750, so at the 50K evaluation.
        "bco": {0: ramp(30_000), 1: ramp(40_000), 2: ramp(None)},
        "fixed_eps_0.01": {0: ramp(None), 1: ramp(None)},
    }


def test_steps_to_thresholds_reached_not_reached_and_partial(tmp_path, toy_curves):
    results = read_results(write_csv(tmp_path / "toy.csv", "toy", toy_curves), "toy")
    assert list(results.curves) == ["sac_eo", "sac", "bco", "fixed_eps_0.01"]
    assert results.expert_return == EXPERT and results.rows == 11 * 12

    sac_eo_95 = steps_to(results.curves["sac_eo"], 950.0)
    assert sac_eo_95.per_seed == (15_000, 20_000, 25_000)
    assert sac_eo_95.seeds_reached == 3 and sac_eo_95.median_seed == 20_000
    # Mean curve at 20K: (960 + 960 + 100 + 860 * 0.8) / 3 = 902.7, at 25K: 960.
    assert sac_eo_95.mean_curve == 25_000
    assert steps_to(results.curves["sac"], 950.0).mean_curve == 50_000

    bco_95 = steps_to(results.curves["bco"], 950.0)
    assert bco_95.per_seed == (30_000, 40_000, None)
    assert bco_95.seeds_reached == 2 and bco_95.median_seed == 40_000
    # Seed 2 holds the mean at (960 + 960 + 900) / 3 < 950.
    assert bco_95.mean_curve is None
    bco_75 = steps_to(results.curves["bco"], 750.0)
    assert bco_75.per_seed == (25_000, 35_000, 50_000) and bco_75.mean_curve == 35_000

    fixed = steps_to(results.curves["fixed_eps_0.01"], 950.0)
    assert (
        fixed.per_seed == (None, None)
        and fixed.mean_curve is None
        and fixed.median_seed is None
    )
    # One of two seeds reached: the median counts the other as never.
    half = steps_to({0: ramp(10_000), 1: ramp(None)}, 950.0)
    assert half.seeds_reached == 1 and half.median_seed is None

    markdown = report.task_markdown(results)
    lines = markdown.splitlines()
    assert "| SAC-EO | 3 | 15K | 3/3 | 20K | 25K | 3/3 | 20K |" in lines
    assert "| SAC | 3 | 40K | 3/3 | 40K | 50K | 3/3 | 50K |" in lines
    assert "| modified BCO | 3 | 35K | 3/3 | 35K | NA | 2/3 | 40K |" in lines
    assert "| fixed eps = 0.01 | 2 | 50K | 2/2 | 50K | NA | 0/2 | NA |" in lines
    assert "SAC-EO / SAC steps to 95% (mean curves): **0.50** (25K / 50K)." in markdown
    assert "Note:" not in markdown


def test_ratio_when_sac_never_reaches(tmp_path):
    curves = {"sac_eo": {0: ramp(20_000)}, "sac": {0: ramp(None, last=80_000)}}
    results = read_results(write_csv(tmp_path / "toy.csv", "toy", curves), "toy")
    assert (
        "SAC-EO at 20K, SAC not within 80K, so the ratio is below **0.25**"
        in report.ratio_line(results, "sac_eo")
    )


def test_sac_eo_is_reported_per_beta_when_the_csv_records_it(tmp_path):
    path = tmp_path / "toy.csv"
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow([*COLUMNS, "beta"])
        for algo, beta, reach in [
            ("sac", "", 40_000),
            ("sac_eo", "100.0", None),
            ("sac_eo", "50", 20_000),
        ]:
            for step, value in ramp(reach).items():
                writer.writerow(["toy", algo, 0, step, value, EXPERT, 1.0, 0.1, beta])
    results = read_results(path, "toy")
    assert list(results.curves) == ["sac_eo_beta_50", "sac_eo_beta_100", "sac"]
    markdown = report.task_markdown(results)
    assert "| SAC-EO (beta 50) | 1 | 20K | 1/1 | 20K | 20K | 1/1 | 20K |" in markdown
    assert (
        "SAC-EO (beta 50) / SAC steps to 95% (mean curves): **0.50** (20K / 40K)."
        in markdown
    )
    assert (
        "SAC-EO (beta 100) / SAC steps to 95% (mean curves): NA (SAC-EO (beta 100) did not reach 95%)."
        in markdown
    )
    # A repeated evaluation is one of the same beta only.
    with path.open("a", newline="") as stream:
        csv.writer(stream).writerow(
            ["toy", "sac_eo", 0, 5000, 1.0, EXPERT, 1.0, 0.1, "50"]
        )
    with pytest.raises(
        ReportError, match=r"toy.csv:\d+: algo sac_eo beta 50 seed 0 step 5000 again"
    ):
        read_results(path, "toy")


def test_mean_and_std_use_the_steps_every_seed_has(tmp_path):
    rng = np.random.default_rng(1)
    seeds = {
        s: {
            step: float(v)
            for step, v in zip(range(5_000, 45_001, 5_000), rng.uniform(0, 900, 9))
        }
        for s in range(4)
    }
    # Seed 3 is still running: only 6 evaluations so far.
    seeds[3] = {step: v for step, v in seeds[3].items() if step <= 30_000}
    results = read_results(
        write_csv(tmp_path / "toy.csv", "toy", {"sac": seeds}), "toy"
    )
    curve = mean_curve(results.curves["sac"])
    values = np.array(
        [[seeds[s][step] for step in range(5_000, 30_001, 5_000)] for s in range(4)]
    )
    np.testing.assert_array_equal(curve.steps, np.arange(5_000, 30_001, 5_000))
    np.testing.assert_allclose(curve.mean, values.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(curve.std, values.std(axis=0, ddof=1), rtol=1e-12)
    final = final_return(results.curves["sac"])
    assert (final.step, final.seeds) == (30_000, 4)
    assert final.mean == pytest.approx(
        values[:, -1].mean()
    ) and final.std == pytest.approx(values[:, -1].std(ddof=1))
    line = f"| SAC | 4 | 30K | {values[:, -1].mean():.1f} ± {values[:, -1].std(ddof=1):.1f} |"
    markdown = report.task_markdown(results)
    assert line in markdown
    assert (
        "Note: SAC's seeds have different evaluation steps (seed 0: 9, seed 1: 9, seed 2: 9, "
        "seed 3: 6); its mean curve and final return use the 6 steps all of them have."
        in markdown
    )
    single = final_return({0: {5_000: 1.0, 10_000: 7.0}})
    assert (single.mean, single.std, single.seeds) == (7.0, None, 1)


def test_cli_writes_tables_valid_pngs_and_the_index(tmp_path, toy_curves):
    write_csv(tmp_path / "toy.csv", "toy", toy_curves)
    write_csv(tmp_path / "other.csv", "other", {"sac": {0: ramp(30_000)}})
    (tmp_path / "notes.md").write_text("SAC-EO wins here.\n")
    result = subprocess.run(
        [sys.executable, str(Path(report.__file__)), "--results", str(tmp_path), "toy"],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    assert result.stdout.split() == [
        str(tmp_path / n) for n in ("toy.md", "toy.png", "README.md")
    ]
    png = (tmp_path / "toy.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and png[12:16] == b"IHDR"
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert (width, height) == (800, 500)
    import matplotlib.image

    pixels = matplotlib.image.imread(tmp_path / "toy.png")
    assert pixels.shape[:2] == (500, 800) and pixels.std() > 0.01  # something is drawn
    assert not (tmp_path / "other.png").exists()  # only the named task is redone...
    index = (tmp_path / "README.md").read_text()
    assert "## other" in index and "## toy" in index  # ...but the index lists every CSV
    assert "SAC-EO wins here." in index
    assert "(toy.png)" in (tmp_path / "toy.md").read_text()

    write_report(tmp_path, [])
    assert (tmp_path / "other.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def write_text_csv(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


GOOD_ROW = "toy,sac,0,5000,812.5,1000\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "task,algo,seed,step,expert_return\n" + "toy,sac,0,5000,1000\n",
            r"toy\.csv:1: missing column\(s\) eval_return",
        ),
        (
            "task,algo,seed,step,eval_return,expert_return\n"
            + GOOD_ROW
            + "toy,sac,0,10000,high,1000\n",
            r"toy\.csv:3: column eval_return: 'high' is not a number",
        ),
        (
            "task,algo,seed,step,eval_return,expert_return\n"
            + GOOD_ROW
            + "toy,sac,zero,10000,800,1000\n",
            r"toy\.csv:3: column seed: 'zero' is not a number",
        ),
        (
            "task,algo,seed,step,eval_return,expert_return\n"
            + GOOD_ROW
            + "toy,sac,0,7500.5,800,1000\n",
            r"toy\.csv:3: column step: '7500\.5' is not an integer",
        ),
        (
            "task,algo,seed,step,eval_return,expert_return\n"
            + GOOD_ROW
            + "toy,sac,0,10000,nan,1000\n",
            r"toy\.csv:3: column eval_return: 'nan' is not finite",
        ),
        (
            "task,algo,seed,step,eval_return,expert_return\n" + "toy,sac,0,5000,800\n",
            r"toy\.csv:2: 6 columns expected",
        ),
        (
            "task,algo,seed,step,eval_return,expert_return\n"
            + "toy,ppo,0,5000,800,1000\n",
            r"toy\.csv:2: column algo: 'ppo' is none of",
        ),
        (
            "task,algo,seed,step,eval_return,expert_return\n"
            + "walker-walk,sac,0,5000,800,1000\n",
            r"toy\.csv:2: column task: 'walker-walk', this file is 'toy''s",
        ),
        (
            "task,algo,seed,step,eval_return,expert_return\n"
            + GOOD_ROW
            + "toy,sac,1,5000,800,990\n",
            r"toy\.csv:3: column expert_return: 990\.0, line 2 says 1000\.0",
        ),
        (
            "task,algo,seed,step,eval_return,expert_return\n" + GOOD_ROW + GOOD_ROW,
            r"toy\.csv:3: algo sac seed 0 step 5000 again \(first on line 2\)",
        ),
        (
            "task,algo,seed,step,eval_return,expert_return\n",
            r"toy\.csv: no rows after the header",
        ),
    ],
    ids=[
        "missing-column",
        "non-numeric-return",
        "non-numeric-seed",
        "fractional-step",
        "nan",
        "short-row",
        "unknown-algo",
        "other-task",
        "two-experts",
        "duplicate",
        "empty",
    ],
)
def test_malformed_csv_names_file_line_and_column(tmp_path, text, message):
    path = write_text_csv(tmp_path / "toy.csv", text)
    with pytest.raises(ReportError, match=message):
        read_results(path, "toy")


def test_cli_reports_bad_input_without_a_traceback(tmp_path):
    write_text_csv(
        tmp_path / "toy.csv",
        "task,algo,seed,step,eval_return,expert_return\n" + "toy,sac,0,5000,x,1000\n",
    )
    run = [sys.executable, str(Path(report.__file__)), "--results", str(tmp_path)]
    bad = subprocess.run(run, check=False, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert (
        f"report: {tmp_path / 'toy.csv'}:2: column eval_return: 'x' is not a number"
        in bad.stderr
    )
    assert "Traceback" not in bad.stderr and not (tmp_path / "README.md").exists()
    missing = subprocess.run(
        [*run, "nosuch"], check=False, capture_output=True, text=True, timeout=120
    )
    assert missing.returncode == 2 and "no nosuch.csv" in missing.stderr


def test_binary_file_is_a_clear_error(tmp_path):
    path = tmp_path / "toy.csv"
    path.write_bytes(
        b"task,algo,seed,step,eval_return,expert_return\n\xff\xfe\x00garbage\n"
    )
    with pytest.raises(ReportError, match=r"toy\.csv: not UTF-8 text"):
        read_results(path, "toy")
