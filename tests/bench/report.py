"""The learning benchmark's report: tables like the paper's Tables II and III, and learning curves.

Reads the raw results ``<results>/<task>.csv`` (columns ``task,algo,seed,step,eval_return,
expert_return``, one row per evaluation; of the other columns only ``beta`` is read: SAC-EO rows
with a beta are reported per beta, "SAC-EO (beta 50)") and writes, per task,
``<task>.md`` (steps to 75% / 95% of the expert return, final returns) and ``<task>.png``
(mean +- std over seeds per algorithm, the expert return dashed), then ``README.md``, the index of
every task in the folder. ``<results>/notes.md``, when present, is included in the index as is.

    python tests/bench/report.py [--results docs/results] [TASK ...]

Definitions (also written under the tables):

- mean curve: per evaluation step that every seed of the algorithm has, the mean over seeds;
- steps to X%: the first step where the mean curve is >= X% of the expert return (NA if never);
  per seed, the first step where that seed's curve is; "median seed" is the median over all N
  seeds with a seed that never got there counting as later than any (NA when fewer than half did);
- final return: mean +- sample std (ddof 1) over seeds at the last step all seeds have.
"""

from __future__ import annotations

import argparse
import csv
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REQUIRED_COLUMNS = ("task", "algo", "seed", "step", "eval_return", "expert_return")
THRESHOLDS = (0.75, 0.95)
NUMBER = r"\d+(\.\d+)?([eE]-?\d+)?"
FIXED_EPS = re.compile(rf"fixed_eps_(?P<eps>{NUMBER})")
# SAC-EO at one beta: the key of its curves when the CSV records the beta.
SAC_EO_AT_BETA = re.compile(rf"sac_eo_beta_(?P<beta>{NUMBER})")
BASE_ALGOS = ("sac_eo", "sac", "bco")
ALGO_LABELS = {"sac_eo": "SAC-EO", "sac": "SAC", "bco": "modified BCO"}
DEFAULT_RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"


class ReportError(Exception):
    """Bad input, naming the file (and line and column where there is one)."""


@dataclass
class TaskResults:
    task: str
    source: Path
    expert_return: float
    # variant (the algo, or `sac_eo_beta_<beta>`) -> seed -> step -> eval_return, each in
    # ascending order once read.
    curves: dict[str, dict[int, dict[int, float]]] = field(default_factory=dict)
    rows: int = 0


@dataclass(frozen=True)
class MeanCurve:
    steps: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    seeds: int


@dataclass(frozen=True)
class Reached:
    """Steps to one threshold: of the mean curve, and of each seed (None: not reached)."""

    mean_curve: int | None
    per_seed: tuple[int | None, ...]

    @property
    def seeds_reached(self) -> int:
        return sum(step is not None for step in self.per_seed)

    @property
    def median_seed(self) -> float | None:
        ordered = sorted(math.inf if step is None else step for step in self.per_seed)
        median = float(np.median(ordered))
        return None if math.isinf(median) else median


@dataclass(frozen=True)
class FinalReturn:
    step: int
    mean: float
    std: float | None
    seeds: int


def algo_label(variant: str) -> str:
    if match := FIXED_EPS.fullmatch(variant):
        return f"fixed eps = {match['eps']}"
    if match := SAC_EO_AT_BETA.fullmatch(variant):
        return f"SAC-EO (beta {match['beta']})"
    return ALGO_LABELS[variant]


def algo_order(variant: str) -> tuple[int, float]:
    if variant in BASE_ALGOS:
        return BASE_ALGOS.index(variant), 0.0
    if match := SAC_EO_AT_BETA.fullmatch(variant):
        return BASE_ALGOS.index("sac_eo"), float(match["beta"])
    return len(BASE_ALGOS), -float(FIXED_EPS.fullmatch(variant)["eps"])


def is_sac_eo(variant: str) -> bool:
    return variant == "sac_eo" or SAC_EO_AT_BETA.fullmatch(variant) is not None


def _number(path: Path, line: int, column: str, text: str, kind: type) -> float | int:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ReportError(
            f"{path}:{line}: column {column}: {text!r} is not a number"
        ) from None
    if not math.isfinite(value):
        raise ReportError(f"{path}:{line}: column {column}: {text!r} is not finite")
    if kind is int:
        if value != int(value):
            raise ReportError(
                f"{path}:{line}: column {column}: {text!r} is not an integer"
            )
        return int(value)
    return value


def read_results(path: Path, task: str) -> TaskResults:
    """One task's CSV, checked row by row (the first bad value stops it, named)."""
    try:
        stream = path.open(newline="")
    except OSError as error:
        raise ReportError(f"{path}: cannot read: {error}") from error
    with stream:
        try:
            return _parse_rows(path, task, csv.DictReader(stream))
        except UnicodeDecodeError as error:
            raise ReportError(f"{path}: not UTF-8 text: {error}") from None
        except csv.Error as error:
            raise ReportError(f"{path}: not a CSV file: {error}") from None


def _parse_rows(path: Path, task: str, reader: csv.DictReader) -> TaskResults:
    header = reader.fieldnames or []
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise ReportError(
            f"{path}:1: missing column(s) {', '.join(missing)} (header: {','.join(header)})"
        )
    results = None
    first_line: dict[tuple[str, int, int], int] = {}
    for row in reader:
        line = reader.line_num
        if None in row or any(row[c] is None for c in REQUIRED_COLUMNS):
            raise ReportError(
                f"{path}:{line}: {len(header)} columns expected, the row has another count"
            )
        if row["task"] != task:
            raise ReportError(
                f"{path}:{line}: column task: {row['task']!r}, this file is {task!r}'s"
            )
        algo = row["algo"]
        if algo not in BASE_ALGOS and not FIXED_EPS.fullmatch(algo):
            raise ReportError(
                f"{path}:{line}: column algo: {algo!r} is none of {', '.join(BASE_ALGOS)}, fixed_eps_<value>"
            )
        variant, which = algo, f"algo {algo}"
        if algo == "sac_eo" and row.get("beta"):
            beta = _number(path, line, "beta", row["beta"], float)
            variant, which = f"sac_eo_beta_{beta:g}", f"algo {algo} beta {beta:g}"
        seed = _number(path, line, "seed", row["seed"], int)
        step = _number(path, line, "step", row["step"], int)
        eval_return = _number(path, line, "eval_return", row["eval_return"], float)
        expert_return = _number(
            path, line, "expert_return", row["expert_return"], float
        )
        if expert_return <= 0:
            raise ReportError(
                f"{path}:{line}: column expert_return: {expert_return} (thresholds need a positive one)"
            )
        if results is None:
            results = TaskResults(task, path, expert_return)
            expert_line = line
        elif expert_return != results.expert_return:
            raise ReportError(
                f"{path}:{line}: column expert_return: {expert_return}, line {expert_line} says "
                f"{results.expert_return}: one expert per task"
            )
        key = (variant, seed, step)
        if key in first_line:
            raise ReportError(
                f"{path}:{line}: {which} seed {seed} step {step} again (first on line {first_line[key]})"
            )
        first_line[key] = line
        results.curves.setdefault(variant, {}).setdefault(seed, {})[step] = eval_return
        results.rows += 1
    if results is None:
        raise ReportError(f"{path}: no rows after the header")
    results.curves = {
        algo: {seed: dict(sorted(c.items())) for seed, c in sorted(seeds.items())}
        for algo, seeds in sorted(
            results.curves.items(), key=lambda item: algo_order(item[0])
        )
    }
    return results


def mean_curve(seeds: dict[int, dict[int, float]]) -> MeanCurve:
    """Mean and sample std over seeds at the steps every seed has (std 0 with one seed)."""
    common = sorted(set.intersection(*(set(curve) for curve in seeds.values())))
    values = np.array(
        [[curve[step] for step in common] for curve in seeds.values()]
    ).reshape(len(seeds), len(common))
    std = values.std(axis=0, ddof=1) if len(seeds) > 1 else np.zeros(len(common))
    return MeanCurve(
        np.array(common, dtype=np.int64), values.mean(axis=0), std, len(seeds)
    )


def first_step_reaching(steps, values, threshold: float) -> int | None:
    for step, value in zip(steps, values, strict=True):
        if value >= threshold:
            return int(step)
    return None


def steps_to(seeds: dict[int, dict[int, float]], threshold: float) -> Reached:
    curve = mean_curve(seeds)
    return Reached(
        mean_curve=first_step_reaching(curve.steps, curve.mean, threshold),
        per_seed=tuple(
            first_step_reaching(c.keys(), c.values(), threshold) for c in seeds.values()
        ),
    )


def final_return(seeds: dict[int, dict[int, float]]) -> FinalReturn | None:
    curve = mean_curve(seeds)
    if len(curve.steps) == 0:
        return None
    return FinalReturn(
        step=int(curve.steps[-1]),
        mean=float(curve.mean[-1]),
        std=float(curve.std[-1]) if curve.seeds > 1 else None,
        seeds=curve.seeds,
    )


def format_steps(step: float | None) -> str:
    if step is None:
        return "NA"
    return f"{step / 1000:g}K"


def ratio_lines(results: TaskResults) -> list[str]:
    """Each SAC-EO variant's steps to 95% over SAC's (mean curves), or why there is no ratio."""
    variants = [v for v in results.curves if is_sac_eo(v)]
    if not variants or "sac" not in results.curves:
        return ["SAC-EO / SAC steps to 95%: needs both algorithms."]
    return [ratio_line(results, variant) for variant in variants]


def ratio_line(results: TaskResults, variant: str) -> str:
    threshold = THRESHOLDS[-1] * results.expert_return
    ours = steps_to(results.curves[variant], threshold).mean_curve
    theirs = steps_to(results.curves["sac"], threshold).mean_curve
    sac_last = final_return(results.curves["sac"])
    name = algo_label(variant)
    if ours is not None and theirs is not None:
        return f"{name} / SAC steps to 95% (mean curves): **{ours / theirs:.2f}** ({format_steps(ours)} / {format_steps(theirs)})."
    if ours is not None and sac_last is not None:
        return (
            f"{name} / SAC steps to 95% (mean curves): {name} at {format_steps(ours)}, SAC not within "
            f"{format_steps(sac_last.step)}, so the ratio is below **{ours / sac_last.step:.2f}**."
        )
    return f"{name} / SAC steps to 95% (mean curves): NA ({name} did not reach 95%)."


def uneven_seeds_notes(results: TaskResults) -> list[str]:
    """A line per algorithm whose seeds were not all evaluated at the same steps."""
    notes = []
    for algo, seeds in results.curves.items():
        per_seed = {seed: len(curve) for seed, curve in seeds.items()}
        common = len(mean_curve(seeds).steps)
        if any(count != common for count in per_seed.values()):
            counts = ", ".join(
                f"seed {seed}: {count}" for seed, count in per_seed.items()
            )
            note = (
                f"Note: {algo_label(algo)}'s seeds have different evaluation steps ({counts}); "
                f"its mean curve and final return use the {common} steps all of them have."
            )
            notes += [note, ""]
    return notes


def task_tables(results: TaskResults) -> str:
    """The task's two tables and the ratio, as markdown (headed at level 3)."""
    expert = results.expert_return
    percents = [f"{int(t * 100)}%" for t in THRESHOLDS]
    lines = [
        (
            f"Expert return {expert:.1f} (75%: {0.75 * expert:.1f}, 95%: {0.95 * expert:.1f}); "
            f"`{results.source.name}`, {results.rows} evaluations."
        ),
        "",
        "### Environment steps to 75% and 95% of the expert return (like Table II)",
        "",
        "| algorithm | seeds | "
        + " | ".join(
            f"{p}: mean curve | {p}: seeds reached | {p}: median seed" for p in percents
        )
        + " |",
        "|---|---:|" + "---:|---:|---:|" * len(THRESHOLDS),
    ]
    for algo, seeds in results.curves.items():
        cells = [algo_label(algo), str(len(seeds))]
        for fraction in THRESHOLDS:
            reached = steps_to(seeds, fraction * expert)
            cells += [
                format_steps(reached.mean_curve),
                f"{reached.seeds_reached}/{len(seeds)}",
                format_steps(reached.median_seed),
            ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        *uneven_seeds_notes(results),
        *(line for ratio in ratio_lines(results) for line in (ratio, "")),
        "### Final return (like Table III)",
        "",
        "| algorithm | seeds | at step | return mean ± std |",
        "|---|---:|---:|---:|",
    ]
    for algo, seeds in results.curves.items():
        final = final_return(seeds)
        if final is None:
            lines.append(
                f"| {algo_label(algo)} | {len(seeds)} | NA (no step all seeds have) | NA |"
            )
            continue
        spread = "" if final.std is None else f" ± {final.std:.1f}"
        lines.append(
            f"| {algo_label(algo)} | {final.seeds} | {format_steps(final.step)} | {final.mean:.1f}{spread} |"
        )
    return "\n".join(lines) + "\n"


DEFINITIONS = """\
Mean curve: per evaluation step that every seed of the algorithm has, the mean eval return over
seeds (each evaluation the mean of the deterministic episodes the harness ran). Steps to X%: the
first evaluation step where the mean curve reaches X% of the expert return, NA if it never does;
"seeds reached": how many seeds' own curves reach it; "median seed": the median over all seeds of
each seed's first step, a seed that never reaches it counting as later than any (so NA when fewer
than half of the seeds reach it). Final return: mean ± sample standard deviation over seeds at the
last step every seed has (no ± with one seed).
"""


def task_markdown(results: TaskResults) -> str:
    return (
        f"# {results.task}\n\n"
        f"![learning curves]({results.task}.png)\n\n"
        f"{task_tables(results)}\n{DEFINITIONS}\n"
        "Generated by `tests/bench/report.py` from the CSV beside this file.\n"
    )


def plot_task(results: TaskResults, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    figure, axes = plt.subplots(figsize=(8, 5), dpi=100)
    for algo, seeds in results.curves.items():
        curve = mean_curve(seeds)
        label = (
            f"{algo_label(algo)} ({curve.seeds} seed{'s' if curve.seeds > 1 else ''})"
        )
        (line,) = axes.plot(curve.steps, curve.mean, label=label, linewidth=1.8)
        axes.fill_between(
            curve.steps,
            curve.mean - curve.std,
            curve.mean + curve.std,
            color=line.get_color(),
            alpha=0.2,
        )
    expert = results.expert_return
    axes.axhline(
        expert,
        color="black",
        linestyle="--",
        linewidth=1.2,
        label=f"expert ({expert:.0f})",
    )
    for fraction in THRESHOLDS:
        axes.axhline(
            fraction * expert, color="grey", linestyle=":", linewidth=0.8, alpha=0.6
        )
        axes.annotate(
            f"{int(fraction * 100)}%",
            (1.0, fraction * expert),
            xycoords=("axes fraction", "data"),
            xytext=(3, 0),
            textcoords="offset points",
            va="center",
            fontsize=8,
            color="grey",
        )
    axes.set_title(f"{results.task}: eval return (mean ± std over seeds)")
    axes.xaxis.set_major_formatter(FuncFormatter(lambda x, _: format_steps(x)))
    axes.set_xlabel("environment steps")
    axes.set_ylabel("eval return")
    axes.grid(alpha=0.3)
    axes.legend(loc="lower right", fontsize=9)
    figure.tight_layout()
    figure.savefig(png, format="png")
    plt.close(figure)


INDEX_INTRO = """\
# Learning benchmark results

Generated by `tests/bench/report.py` (edits here are overwritten; put notes in `notes.md`, which is
included below as is). Raw results: one CSV per task, one row per evaluation, columns
`task,algo,seed,step,eval_return,expert_return` (of the extra columns only `beta` is read).
Algorithms: SAC-EO (adaptive eps_k, labelled with its beta where the CSV has one), SAC (no
expert term), modified BCO (beta = 0), fixed eps.

Regenerate (needs matplotlib: `scripts/setup-venv results`):

```sh
.venv/bin/python tests/bench/report.py                  # every docs/results/*.csv
.venv/bin/python tests/bench/report.py walker-stand     # one task's .md and .png, and this index
```
"""


def index_markdown(tasks: list[TaskResults], notes: str | None) -> str:
    parts = [INDEX_INTRO]
    if notes:
        parts.append(f"## Notes\n\n{notes.strip()}\n")
    if not tasks:
        parts.append("No results yet: no `<task>.csv` in this folder.\n")
    for results in tasks:
        parts.append(
            f"## {results.task}\n\n[details]({results.task}.md) · ![{results.task}]({results.task}.png)\n\n"
            f"{task_tables(results)}"
        )
    parts.append(f"## Definitions\n\n{DEFINITIONS}")
    return "\n".join(parts)


def write_report(results_dir: Path, tasks: list[str]) -> list[Path]:
    """Writes the selected tasks' .md and .png (every CSV's when none) and the index."""
    available = sorted(p.stem for p in results_dir.glob("*.csv"))
    unknown = [t for t in tasks if t not in available]
    if unknown:
        raise ReportError(f"{results_dir}: no {', '.join(f'{t}.csv' for t in unknown)}")
    every = [read_results(results_dir / f"{task}.csv", task) for task in available]
    written = []
    for results in every:
        if tasks and results.task not in tasks:
            continue
        md, png = (
            results_dir / f"{results.task}.md",
            results_dir / f"{results.task}.png",
        )
        md.write_text(task_markdown(results))
        plot_task(results, png)
        written += [md, png]
    notes = results_dir / "notes.md"
    index = results_dir / "README.md"
    index.write_text(
        index_markdown(every, notes.read_text() if notes.is_file() else None)
    )
    return [*written, index]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--results",
        type=Path,
        default=DEFAULT_RESULTS,
        help="folder of <task>.csv files",
    )
    parser.add_argument(
        "tasks", nargs="*", metavar="TASK", help="tasks to redo (default: every CSV)"
    )
    args = parser.parse_args(argv)
    try:
        written = write_report(args.results, args.tasks)
    except ReportError as error:
        print(f"report: {error}", file=sys.stderr)
        return 2
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
