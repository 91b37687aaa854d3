"""The results report on synthetic CSVs: thresholds, NA, partial seeds, per-seed accounting,
variants (algo, beta, sac_overrides), confidence intervals, the index's tables, PNG, errors."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import report
import rl_stats
from report import (
    SAC,
    ReportError,
    Variant,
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
    "sac_overrides",
]


def ramp(
    reach_95_at: int | None, last: int = 60_000, start: float = 100.0
) -> dict[int, float]:
    """An eval curve every 5K steps rising linearly to 960 at `reach_95_at` (never: to 900)."""
    steps = range(5_000, last + 1, 5_000)
    top, at = (960.0, reach_95_at) if reach_95_at else (900.0, last)
    return {s: start + (top - start) * min(1.0, s / at) for s in steps}


def write_csv(
    path: Path,
    task: str,
    curves: dict[str, dict[int, dict[int, float]]],
    expert: float = EXPERT,
) -> Path:
    """Curves keyed by algo, or by (algo, sac_overrides); with the sac_overrides column."""
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(COLUMNS)
        for key, seeds in curves.items():
            algo, overrides = (key, "") if isinstance(key, str) else key
            for seed, curve in seeds.items():
                for step, value in curve.items():
                    writer.writerow(
                        [
                            task,
                            algo,
                            seed,
                            step,
                            repr(value),
                            expert,
                            12.5,
                            0.3,
                            overrides,
                        ]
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
    sac_eo, bco, fixed_eps = (
        Variant("sac_eo"),
        Variant("bco"),
        Variant("fixed_eps_0.01"),
    )
    assert list(results.curves) == [sac_eo, SAC, bco, fixed_eps]
    assert results.expert_return == EXPERT and results.rows == 11 * 12

    sac_eo_95 = steps_to(results.curves[sac_eo], 950.0)
    assert sac_eo_95.per_seed == (15_000, 20_000, 25_000)
    assert sac_eo_95.seeds_reached == 3 and sac_eo_95.median_seed == 20_000
    # Mean curve at 20K: (960 + 960 + 100 + 860 * 0.8) / 3 = 902.7, at 25K: 960.
    assert sac_eo_95.mean_curve == 25_000
    # Per seed: (15K + 20K + 25K) / 3 = 20K, nobody censored.
    assert sac_eo_95.seed_mean == 20_000 and sac_eo_95.censored == 0
    assert steps_to(results.curves[SAC], 950.0).mean_curve == 50_000

    bco_95 = steps_to(results.curves[bco], 950.0)
    assert bco_95.per_seed == (30_000, 40_000, None)
    assert bco_95.seeds_reached == 2 and bco_95.median_seed == 40_000
    # Seed 2 holds the mean at (960 + 960 + 900) / 3 < 950.
    assert bco_95.mean_curve is None
    # Seed 2 never gets there: it counts as its last evaluated step, 60K: (30 + 40 + 60) / 3.
    assert bco_95.seed_mean == pytest.approx(130_000 / 3) and bco_95.censored == 1
    bco_75 = steps_to(results.curves[bco], 750.0)
    assert bco_75.per_seed == (25_000, 35_000, 50_000) and bco_75.mean_curve == 35_000

    fixed = steps_to(results.curves[fixed_eps], 950.0)
    assert (
        fixed.per_seed == (None, None)
        and fixed.mean_curve is None
        and fixed.median_seed is None
        and fixed.seed_mean == 60_000
    )
    # A seed's own last step counts, not the last step the seeds share.
    uneven = steps_to({0: ramp(None, last=30_000), 1: ramp(10_000)}, 950.0)
    assert uneven.last_steps == (30_000, 60_000) and uneven.seed_mean == 20_000
    # One of two seeds reached: the median counts the other as never.
    half = steps_to({0: ramp(10_000), 1: ramp(None)}, 950.0)
    assert half.seeds_reached == 1 and half.median_seed is None

    markdown = report.task_markdown(results)
    lines = markdown.splitlines()
    # 75% (750) is passed at 0.756 of the way to a seed's 95% step: SAC-EO seeds at 15K, 20K,
    # 20K (mean 18.3K); SAC's at 40K; BCO's 25K, 35K, 50K (36.7K); fixed eps 50K (its curve
    # rises to 900 at 60K, 750 at 48.75K). The last column: 20K / 50K, BCO >= 43.3K / 50K,
    # fixed eps >= 60K / 50K ("≥": seeds that never reached 95% count at their last step).
    assert (
        "| SAC-EO (default) | 3 | 15K | 3/3 | 20K | 18.3K | 25K | 3/3 | 20K | 20K | 0.40 |"
        in lines
    )
    assert "| SAC | 3 | 40K | 3/3 | 40K | 40K | 50K | 3/3 | 50K | 50K | 1.00 |" in lines
    assert (
        "| modified BCO | 3 | 35K | 3/3 | 35K | 36.7K | NA | 2/3 | 40K | ≥43.3K | ≥0.87 |"
        in lines
    )
    assert (
        "| fixed eps = 0.01 | 2 | 50K | 2/2 | 50K | 50K | NA | 0/2 | NA | ≥60K | ≥1.20 |"
        in lines
    )
    assert (
        "SAC-EO (default) / SAC steps to 95% (mean curves): **0.50** (25K / 50K). "
        "Per-seed means: **0.40** (20K / 50K)." in lines
    )
    # Ratios for SAC-EO variants only.
    assert sum(line.startswith("SAC-EO") for line in lines) == 1
    assert "modified BCO / SAC" not in markdown
    assert "Note:" not in markdown


def test_ratio_when_sac_never_reaches(tmp_path):
    curves = {"sac_eo": {0: ramp(20_000)}, "sac": {0: ramp(None, last=80_000)}}
    results = read_results(write_csv(tmp_path / "toy.csv", "toy", curves), "toy")
    line = report.ratio_line(results, Variant("sac_eo"))
    assert (
        "SAC-EO (default) at 20K, SAC not within 80K, so the ratio is below **0.25**"
        in line
    )
    # Per seed SAC's never counts at its last step, 80K: 20K / 80K, at most (SAC censored).
    assert (
        "Per-seed means: **≤0.25** (20K / ≥80K; seeds that never reached it, counted at "
        "their last evaluated step: 1 of 1 SAC)." in line
    )


def write_variants_csv(path: Path, rows, beta_column: bool = True) -> Path:
    """rows: (algo, beta, sac_overrides, seed, curve); `sac_overrides` None: no such column."""
    overrides_column = rows[0][2] is not None
    header = [*COLUMNS[:-1], *(["beta"] if beta_column else [])]
    header += ["sac_overrides"] if overrides_column else []
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        for algo, beta, overrides, seed, curve in rows:
            for step, value in curve.items():
                row = ["toy", algo, seed, step, value, EXPERT, 1.0, 0.1]
                row += [beta] if beta_column else []
                row += [overrides] if overrides_column else []
                writer.writerow(row)
    return path


def test_variants_by_algo_beta_and_overrides(tmp_path):
    both = "sac.policy_loss_scale=mean_abs_q sac.expert_error_units=delta_std"
    path = write_variants_csv(
        tmp_path / "toy.csv",
        [
            ("fixed_eps_0.01", "", "", 0, ramp(None)),
            ("sac", "", "", 0, ramp(40_000)),
            ("bco", "", "", 0, ramp(None)),
            ("sac_eo_paper", "100.0", both, 0, ramp(30_000)),
            ("sac_eo_paper", "100.0", "", 0, ramp(None)),
            ("sac_eo_paper", "50", "", 0, ramp(20_000)),
            ("sac_eo_paper", "", "", 0, ramp(None)),
            ("sac_eo", "1.0", "sac.model_batches=shared", 0, ramp(35_000)),
            ("sac_eo", "1.0", "", 0, ramp(10_000)),
            ("fixed_eps_0.1", "", "", 0, ramp(None)),
            # SAC with an override is not the baseline.
            ("sac", "", "sac.actor_lr=0.001", 0, ramp(5_000)),
        ],
    )
    results = read_results(path, "toy")
    assert [v.label for v in results.curves] == [
        "SAC-EO (default)",
        "SAC-EO (default; model_batches=shared)",
        "SAC-EO (paper)",
        "SAC-EO (paper, beta 50)",
        "SAC-EO (paper, beta 100)",
        # The overrides sorted by name, whatever their order in the CSV.
        "SAC-EO (paper, beta 100; expert_error_units=delta_std, policy_loss_scale=mean_abs_q)",
        "SAC",
        "SAC (actor_lr=0.001)",
        "modified BCO",
        "fixed eps = 0.1",
        "fixed eps = 0.01",
    ]
    paper = Variant(
        "sac_eo_paper",
        100.0,
        (
            ("sac.expert_error_units", "delta_std"),
            ("sac.policy_loss_scale", "mean_abs_q"),
        ),
    )
    assert paper in results.curves and paper.is_sac_eo
    # The default's beta column is not part of its key (an override of it would be).
    assert Variant("sac_eo") in results.curves
    markdown = report.task_markdown(results)
    ratios = [line for line in markdown.splitlines() if " / SAC steps to 95%" in line]
    assert [line.split(" / SAC")[0] for line in ratios] == [
        v.label for v in results.curves if v.is_sac_eo
    ]
    assert (
        "SAC-EO (default; model_batches=shared) / SAC steps to 95% (mean curves): **0.88** "
        "(35K / 40K)." in markdown
    )
    assert (
        "SAC-EO (paper, beta 50) / SAC steps to 95% (mean curves): **0.50** (20K / 40K)."
        in markdown
    )
    assert (
        "SAC-EO (paper, beta 100) / SAC steps to 95% (mean curves): NA (SAC-EO (paper, beta 100) "
        "did not reach 95%)." in markdown
    )
    assert (
        "| SAC (actor_lr=0.001) | 1 | 5K | 1/1 | 5K | 5K | 5K | 1/1 | 5K | 5K | 0.12 |"
        in (markdown)
    )

    # A repeated evaluation is one of the same variant only: other overrides are another.
    with path.open("a", newline="") as stream:
        csv.writer(stream).writerow(
            ["toy", "sac_eo", 1, 5000, 1.0, EXPERT, 1.0, 0.1, "", "sac.model_batches=x"]
        )
    assert read_results(path, "toy").rows == results.rows + 1
    with path.open("a", newline="") as stream:
        csv.writer(stream).writerow(
            [
                "toy",
                "sac_eo_paper",
                0,
                5000,
                1.0,
                EXPERT,
                1.0,
                0.1,
                "1e2",
                "sac.expert_error_units=delta_std sac.policy_loss_scale=mean_abs_q",
            ]
        )
    with pytest.raises(
        ReportError,
        match=r"toy.csv:\d+: algo sac_eo_paper beta 100 sac_overrides "
        r"sac.expert_error_units=delta_std sac.policy_loss_scale=mean_abs_q seed 0 step 5000 again",
    ):
        read_results(path, "toy")


def test_a_csv_without_sac_overrides_has_none(tmp_path):
    rows = [
        ("sac_eo_paper", "100", None, 0, ramp(20_000)),
        ("sac", "", None, 0, ramp(40_000)),
        ("bco", "", None, 0, ramp(None)),
    ]
    results = read_results(write_variants_csv(tmp_path / "toy.csv", rows), "toy")
    assert list(results.curves) == [Variant("sac_eo_paper", 100.0), SAC, Variant("bco")]
    assert (
        "SAC-EO (paper, beta 100) / SAC steps to 95% (mean curves): **0.50** (20K / 40K)."
        in report.task_markdown(results)
    )
    # Nor a beta column: the paper rule's variant without a beta.
    bare = write_variants_csv(tmp_path / "bare.csv", rows, beta_column=False)
    assert [v.label for v in read_results(bare, "toy").curves] == [
        "SAC-EO (paper)",
        "SAC",
        "modified BCO",
    ]
    # sac_eo rows from before the column ran the paper's rule: refused, saying so.
    old = write_variants_csv(
        tmp_path / "old.csv", [*rows, ("sac_eo", "100", None, 0, ramp(None))]
    )
    with pytest.raises(
        ReportError,
        match=r"old\.csv:\d+: column algo: 'sac_eo' in a CSV without a sac_overrides column.*"
        r"relabel them sac_eo_paper",
    ):
        read_results(old, "toy")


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
    curve = mean_curve(results.curves[SAC])
    values = np.array(
        [[seeds[s][step] for step in range(5_000, 30_001, 5_000)] for s in range(4)]
    )
    np.testing.assert_array_equal(curve.steps, np.arange(5_000, 30_001, 5_000))
    np.testing.assert_allclose(curve.mean, values.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(curve.std, values.std(axis=0, ddof=1), rtol=1e-12)
    final = final_return(results.curves[SAC])
    assert (final.step, final.seeds) == (30_000, 4)
    assert final.mean == pytest.approx(
        values[:, -1].mean()
    ) and final.std == pytest.approx(values[:, -1].std(ddof=1))
    np.testing.assert_allclose(
        curve.sem, values.std(axis=0, ddof=1) / np.sqrt(4), rtol=1e-12
    )
    last = values[:, -1]
    mean_ci = rl_stats.stratified_bootstrap_ci(rl_stats.aggregate_mean, [last])
    iqm_ci = rl_stats.stratified_bootstrap_ci(rl_stats.aggregate_iqm, [last])
    line = (
        f"| SAC | 4 | 30K | {last.mean():.1f} ± {last.std(ddof=1):.1f} | "
        f"{last.mean():.1f} [{mean_ci.low:.1f}, {mean_ci.high:.1f}] | "
        f"{iqm_ci.estimate:.1f} [{iqm_ci.low:.1f}, {iqm_ci.high:.1f}] |"
    )
    markdown = report.task_markdown(results)
    assert line in markdown
    assert (
        "Note: SAC's seeds have different evaluation steps (seed 0: 9, seed 1: 9, seed 2: 9, "
        "seed 3: 6); its mean curve and final return use the 6 steps all of them have."
        in markdown
    )
    single = final_return({0: {5_000: 1.0, 10_000: 7.0}})
    assert (single.mean, single.std, single.seeds) == (7.0, None, 1)
    assert np.isnan(mean_curve({0: {5_000: 1.0}}).sem).all()


def test_final_returns_with_intervals_and_probability_of_improvement(tmp_path):
    def constant(value):
        return {step: value for step in range(5_000, 20_001, 5_000)}

    finals = {
        # Final returns 100, 200, 300, 1000: mean 400; IQM cuts int(0.25 * 4) = 1 from each
        # end: (200 + 300) / 2 = 250.
        "sac": {s: constant(v) for s, v in enumerate([100.0, 200.0, 300.0, 1000.0])},
        # Every seed 1500: every resample too, so the intervals are the point; every run beats
        # every SAC run: P = 1 in every resample.
        "sac_eo": {s: constant(1500.0) for s in range(3)},
        # Exactly SAC's runs: every pair a tie or a win half the time, P = 0.5.
        "sac_eo_paper": {
            s: constant(v) for s, v in enumerate([100.0, 200.0, 300.0, 1000.0])
        },
        # Below every SAC run: P = 0.
        "bco": {0: constant(50.0), 1: constant(60.0)},
        # One seed: no interval to give.
        "fixed_eps_0.5": {0: constant(250.0)},
    }
    results = read_results(write_csv(tmp_path / "toy.csv", "toy", finals), "toy")
    lines = report.task_markdown(results).splitlines()
    sac_row = next(
        line for line in lines if line.startswith("| SAC | 4 | 20K | 400.0 ± ")
    )
    mean_cell, iqm_cell = sac_row.split(" | ")[4:6]
    assert mean_cell.startswith("400.0 [") and iqm_cell.startswith("250.0 [")
    low, high = (float(x) for x in iqm_cell[len("250.0 [") : -len("] |")].split(", "))
    assert 100.0 <= low < 250.0 < high <= 1000.0
    assert (
        "| SAC-EO (default) | 3 | 20K | 1500.0 ± 0.0 | 1500.0 [1500.0, 1500.0] | "
        "1500.0 [1500.0, 1500.0] |" in lines
    )
    assert (
        "| fixed eps = 0.5 | 1 | 20K | 250.0 | 250.0 (1 seed: no CI) | 250.0 (1 seed: no CI) |"
        in lines
    )
    assert "| SAC-EO (default) | 20K | 3 / 4 | 1.00 [1.00, 1.00] |" in lines
    paper = next(
        line for line in lines if line.startswith("| SAC-EO (paper) | 20K | 4 / 4 | ")
    )
    assert paper.startswith("| SAC-EO (paper) | 20K | 4 / 4 | 0.50 [")
    assert "| modified BCO | 20K | 2 / 4 | 0.00 [0.00, 0.00] |" in lines
    # P(X > Y) at the last step every seed of both has, here 15K, not the variant's own 20K.
    short = {"sac": {0: constant(10.0)}, "sac_eo": {0: {5_000: 5.0, 15_000: 20.0}}}
    found = report.improvement_over_sac(
        read_results(write_csv(tmp_path / "short.csv", "short", short), "short"),
        Variant("sac_eo"),
    )
    assert (found.step, found.probability.estimate) == (15_000, 1.0)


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
    assert (
        "[other](other.md)" in index and "[toy](toy.md)" in index
    )  # ...but the index lists every CSV
    assert "[notes.md](notes.md)" in index and "SAC-EO wins here." not in index
    assert "(toy.png)" in (tmp_path / "toy.md").read_text()

    write_report(tmp_path, [])
    assert (tmp_path / "other.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def constant(value: float, last: int = 20_000) -> dict[int, float]:
    return {step: value for step in range(5_000, last + 1, 5_000)}


def test_index_opens_with_table_ii_beside_the_paper_then_aggregates_then_curves(
    tmp_path,
):
    write_csv(
        tmp_path / "walker-stand.csv",
        "walker-stand",
        {
            "sac_eo": {0: ramp(20_000), 1: ramp(20_000)},
            "sac": {0: ramp(50_000), 1: ramp(50_000)},
            "bco": {0: ramp(None)},
        },
    )
    write_csv(
        tmp_path / "toy.csv",
        "toy",
        {"sac_eo_paper": {0: ramp(30_000)}, "sac": {0: ramp(40_000)}},
    )
    (tmp_path / "notes.md").write_text("## A note\n\nSomething measured.\n")
    write_report(tmp_path, [])
    index = (tmp_path / "README.md").read_text()
    lines = index.splitlines()
    # The paper's Table II numbers (walker-stand: SAC-EO 29K / 48K, SAC 47K / 268K), "—" where
    # it has no such algorithm or task; ours from the mean curves (75%: 0.756 of the way to
    # the 95% step, so 20K for SAC-EO, 40K for SAC, 25K for toy's SAC-EO at 22.7K; BCO's
    # curve reaches 750 at 48.75K).
    assert (
        "| walker-stand | SAC-EO (default) | 2 | 60K | 20K | 29K | 20K | 48K | 20K | 0.40 |"
        in lines
    )
    assert (
        "| walker-stand | SAC | 2 | 60K | 40K | 47K | 50K | 268K | 50K | 1.00 |"
        in lines
    )
    assert (
        "| walker-stand | modified BCO | 1 | 60K | 50K | — | NA | — | ≥60K | ≥1.20 |"
        in lines
    )
    assert (
        "| toy | SAC-EO (paper) | 1 | 60K | 25K | — | 30K | — | 30K | 0.75 |" in lines
    )
    headings = [
        "## Steps to 75% and 95% of the expert return, beside the paper's Table II",
        "## Aggregate over tasks: expert-normalized final returns",
        "## Learning curves (mean over seeds ± one standard error)",
        "## Notes",
        "## Per task",
        "## Definitions",
    ]
    positions = [lines.index(heading) for heading in headings]
    assert positions == sorted(positions)
    assert lines[0] == "# Learning benchmark results" and positions[0] < 10
    curves = "\n".join(lines[positions[2] : positions[3]])
    assert "![toy](toy.png)" in curves and "![walker-stand](walker-stand.png)" in curves
    assert "(seeds resampled within" in index and "one standard error" in index
    assert "- [toy](toy.md)" in lines and "- [walker-stand](walker-stand.md)" in lines


def test_aggregates_over_tasks_by_hand(tmp_path):
    # alpha (expert 500): SAC-EO 500, 500 -> normalized 1, 1; SAC 250, 250 -> 0.5, 0.5.
    write_csv(
        tmp_path / "alpha.csv",
        "alpha",
        {
            "sac_eo": {0: constant(500.0), 1: constant(500.0)},
            "sac": {0: constant(250.0), 1: constant(250.0)},
        },
        expert=500.0,
    )
    # beta (expert 1000): SAC-EO 0, 0.2, 0.8, 0.8; SAC 0.9 four times.
    write_csv(
        tmp_path / "beta.csv",
        "beta",
        {
            "sac_eo": {
                s: constant(v) for s, v in enumerate([0.0, 200.0, 800.0, 800.0])
            },
            "sac": {s: constant(900.0) for s in range(4)},
        },
    )
    # gamma: SAC-EO with no step in common with SAC. delta: BCO without SAC, so no aggregate
    # for BCO.
    write_csv(
        tmp_path / "gamma.csv",
        "gamma",
        {"sac_eo": {0: {2_500: 1.0}}, "sac": {0: {5_000: 1.0}}},
    )
    write_csv(tmp_path / "delta.csv", "delta", {"bco": {0: constant(1.0)}})
    tasks = [
        read_results(tmp_path / f"{task}.csv", task)
        for task in ("alpha", "beta", "gamma", "delta")
    ]
    found, skipped = report.aggregates(tasks)
    assert [row.variant for row in found] == [Variant("sac_eo")]
    (row,) = found
    assert row.tasks == ("alpha", "beta") and (row.runs, row.sac_runs) == (6, 6)
    assert skipped == [
        (
            "gamma: SAC-EO (default) and SAC have no evaluation step that every seed of both "
            "has; left out of its aggregate."
        )
    ]
    # IQM of the pooled 0, 0.2, 0.8, 0.8, 1, 1: int(1.5) = 1 cut from each end, (0.2 + 0.8 +
    # 0.8 + 1) / 4 = 0.7. Mean: of the task means 1 and 0.45, 0.725 (pooled it would be 0.633).
    assert row.iqm.estimate == pytest.approx(0.7)
    assert row.mean.estimate == pytest.approx(0.725)
    assert row.iqm.contains(0.7) and row.mean.contains(0.725)
    # SAC: constant within each task, so a stratified resample never moves it: IQM of 0.5,
    # 0.5, 0.9 x 4 -> 0.5, 0.9, 0.9, 0.9 -> 0.8; mean (0.5 + 0.9) / 2 = 0.7.
    assert (row.sac_iqm.estimate, row.sac_iqm.low, row.sac_iqm.high) == pytest.approx(
        (0.8, 0.8, 0.8)
    )
    assert (
        row.sac_mean.estimate,
        row.sac_mean.low,
        row.sac_mean.high,
    ) == pytest.approx((0.7, 0.7, 0.7))
    # P(SAC-EO > SAC): 1 on alpha, 0 on beta (0.8 < 0.9), 0.5 in every resample too.
    assert (
        row.improvement.estimate,
        row.improvement.low,
        row.improvement.high,
    ) == pytest.approx((0.5, 0.5, 0.5))
    table = "\n".join(report.aggregate_table(tasks))
    assert "| SAC-EO (default) | alpha, beta | 6 / 6 | 0.70 [" in table
    assert (
        "| 0.80 [0.80, 0.80] | 0.72 [" in table
    )  # 0.725 to two decimals: binary 0.7249...
    assert "| 0.70 [0.70, 0.70] | 0.50 [0.50, 0.50] |" in table
    assert "gamma: SAC-EO (default) and SAC have no evaluation step" in table


def test_curves_shade_the_standard_error(tmp_path, monkeypatch):
    import matplotlib.axes

    bands, titles = [], []
    fill_between = matplotlib.axes.Axes.fill_between
    set_title = matplotlib.axes.Axes.set_title

    def record_band(self, x, y1, y2, **kwargs):
        bands.append((np.asarray(x), np.asarray(y1), np.asarray(y2)))
        return fill_between(self, x, y1, y2, **kwargs)

    def record_title(self, label, *args, **kwargs):
        titles.append(label)
        return set_title(self, label, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "fill_between", record_band)
    monkeypatch.setattr(matplotlib.axes.Axes, "set_title", record_title)
    # Two seeds at 10 and 20 (std 7.07, standard error 5), two at 0 and 100 (std 70.7,
    # standard error 50); a single seed gets no band.
    curves = {
        "sac": {0: constant(10.0), 1: constant(20.0)},
        "bco": {0: constant(0.0), 1: constant(100.0)},
        "fixed_eps_0.5": {0: constant(3.0)},
    }
    results = read_results(write_csv(tmp_path / "toy.csv", "toy", curves), "toy")
    report.plot_task(results, tmp_path / "toy.png")
    assert len(bands) == 2
    (_, low, high), (_, bco_low, bco_high) = bands
    np.testing.assert_allclose(low, 10.0)
    np.testing.assert_allclose(high, 20.0)
    np.testing.assert_allclose(bco_low, 0.0)
    np.testing.assert_allclose(bco_high, 100.0)
    assert titles and "standard error" in titles[0] and "std" not in titles[0]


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
            (
                r"toy\.csv:2: column algo: 'ppo' is none of sac_eo, sac_eo_paper, sac, bco, "
                r"fixed_eps_<value>"
            ),
        ),
        (
            "task,algo,seed,step,eval_return,expert_return,sac_overrides\n"
            + "toy,sac,0,5000,800,1000,\n"
            + "toy,sac,0,10000,800,1000,expert_error_units=delta_std\n",
            (
                r"toy\.csv:3: column sac_overrides: 'expert_error_units=delta_std' is not "
                r"sac\.<name>=<value>"
            ),
        ),
        (
            "task,algo,seed,step,eval_return,expert_return,sac_overrides\n"
            + "toy,sac_eo,0,5000,800,1000,sac.beta=2 sac.model_batches\n",
            (
                r"toy\.csv:2: column sac_overrides: 'sac\.model_batches' is not sac\.<name>=<value> "
                r"\(the column: 'sac\.beta=2 sac\.model_batches'\)"
            ),
        ),
        (
            "task,algo,seed,step,eval_return,expert_return,sac_overrides\n"
            + "toy,sac_eo,0,5000,800,1000,sac.beta=2 sac.beta=3\n",
            r"toy\.csv:2: column sac_overrides: sac\.beta twice",
        ),
        (
            "task,algo,seed,step,eval_return,expert_return,beta,sac_overrides\n"
            + "toy,sac_eo_paper,0,5000,800,1000,big,\n",
            r"toy\.csv:2: column beta: 'big' is not a number",
        ),
        (
            "task,algo,seed,step,eval_return,expert_return,sac_overrides\n"
            + "toy,sac,0,5000,800,1000,,extra\n",
            r"toy\.csv:2: 7 columns expected",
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
        "override-without-sac-prefix",
        "override-without-value",
        "override-twice",
        "bad-beta",
        "long-row",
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


def test_ablations_against_the_default_count_speed_and_the_end(tmp_path):
    # The default reaches 900 by 10K; the ablation gets there too but starts at 0, so the two
    # end level (P = 0.5: every pair a tie) while the default's mean over the steps, 850,
    # beats the ablation's 450 in every pair (P = 1). The ablation's extra 15K evaluation is
    # not a step the default has, so it is left out.
    default = {s: {5_000: 800.0, 10_000: 900.0} for s in range(3)}
    slower = {s: {5_000: 0.0, 10_000: 900.0, 15_000: 1000.0} for s in range(3)}
    curves = {
        "sac": {0: {5_000: 0.0, 10_000: 10.0}},
        "sac_eo": default,
        ("sac_eo", "sac.expert_pull=raw"): slower,
    }
    results = read_results(write_csv(tmp_path / "abl.csv", "abl", curves), "abl")
    lines = report.task_markdown(results).splitlines()
    assert (
        "| SAC-EO (default; expert_pull=raw) | 3 / 3 | 5K-10K | 450.0 [450.0, 450.0] | "
        "850.0 [850.0, 850.0] | 1.00 [1.00, 1.00] | 0.50 [0.50, 0.50] |" in lines
    )
    # Without the default's runs, or without any ablation, there is no such table.
    del curves["sac_eo"]
    alone = read_results(write_csv(tmp_path / "alone.csv", "alone", curves), "alone")
    assert "### Ablations" not in report.task_markdown(alone)
    ablation = Variant("sac_eo", None, (("sac.expert_pull", "raw"),))
    assert report.against_default(alone, ablation) is None
    plain = {"sac": curves["sac"], "sac_eo": default}
    assert "### Ablations" not in report.task_markdown(
        read_results(write_csv(tmp_path / "plain.csv", "plain", plain), "plain")
    )
