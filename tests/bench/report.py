"""The learning benchmark's report: tables like the paper's Tables II and III, field-standard
statistics (rliable's, from ``rl_stats.py``) and learning curves.

Reads the raw results ``<results>/<task>.csv`` (columns ``task,algo,seed,step,eval_return,
expert_return``, one row per evaluation; of the other columns ``beta`` and ``sac_overrides`` are
read) and writes, per task, ``<task>.md`` (steps to 75% / 95% of the expert return, final returns
with confidence intervals, probability of improvement over SAC) and ``<task>.png`` (mean and
standard error over seeds per variant, the expert return dashed), then ``README.md``, the index of
every task in the folder: a Table II-style table next to the paper's numbers, aggregate statistics
over tasks, the curves, then links to ``<results>/notes.md`` (the dated history, when present) and
to each task's tables.

    python tests/bench/report.py [--results docs/results] [TASK ...]

Variants: one per (algo, beta for ``sac_eo_paper``, ``sac_overrides``). Algorithms: ``sac_eo``
(the learner's default configuration, "SAC-EO (default)"), ``sac_eo_paper`` (the paper's rule,
"SAC-EO (paper, beta 100)"), ``sac``, ``bco`` (modified BCO), ``fixed_eps_<value>``; a variant
with overrides is labelled with them, "SAC-EO (paper, beta 100; expert_error_units=delta_std)".
A CSV without a ``sac_overrides`` column has none; its ``sac_eo`` rows would predate the
scale-free default (they ran the paper's rule), so they are refused, asking for the relabelling.
The baseline of every ratio and probability of improvement is SAC at its own defaults (``sac``,
no overrides).

Definitions: ``DEFINITIONS`` below (also written under the tables).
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
import rl_stats

REQUIRED_COLUMNS = ("task", "algo", "seed", "step", "eval_return", "expert_return")
THRESHOLDS = (0.75, 0.95)
NUMBER = r"\d+(\.\d+)?([eE]-?\d+)?"
FIXED_EPS = re.compile(rf"fixed_eps_(?P<eps>{NUMBER})")
# One sac_overrides token: a learner parameter and its value, as the harness writes them.
OVERRIDE = re.compile(r"(?P<name>sac\.[A-Za-z_][A-Za-z0-9_.]*)=(?P<value>[^\s=]+)")
ALGOS = ("sac_eo", "sac_eo_paper", "sac", "bco")
SAC_EO_ALGOS = ("sac_eo", "sac_eo_paper")
ALGO_NAMES = {
    "sac_eo": "SAC-EO",
    "sac_eo_paper": "SAC-EO",
    "sac": "SAC",
    "bco": "modified BCO",
}
# Table II of the paper (Ozcan et al., "A Model-Based Approach for Improving Reinforcement Learning
# Efficiency Leveraging Expert Observations"): steps to (75 %, 95 %) of its expert, 5 seeds, None
# where it writes NA (not within one million steps). Its MPO column has no counterpart here.
PAPER_TABLE_II: dict[str, dict[str, tuple[int | None, int | None]]] = {
    "cheetah-run": {"sac": (368_000, None), "sac_eo": (265_000, 770_000)},
    "hopper-hop": {"sac": (None, None), "sac_eo": (None, None)},
    "hopper-stand": {"sac": (250_000, 627_000), "sac_eo": (227_000, 287_000)},
    "walker-run": {"sac": (None, None), "sac_eo": (330_000, None)},
    "walker-walk": {"sac": (139_000, 357_000), "sac_eo": (83_000, 185_000)},
    "walker-stand": {"sac": (47_000, 268_000), "sac_eo": (29_000, 48_000)},
}
BOOTSTRAP_SEED = 0
DEFAULT_RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"


class ReportError(Exception):
    """Bad input, naming the file (and line and column where there is one)."""


@dataclass(frozen=True)
class Variant:
    """One configuration's runs: the algo, the paper rule's beta where recorded, the overrides
    as sorted (``sac.<name>``, value) pairs."""

    algo: str
    beta: float | None = None
    overrides: tuple[tuple[str, str], ...] = ()

    @property
    def is_sac_eo(self) -> bool:
        return self.algo in SAC_EO_ALGOS

    @property
    def label(self) -> str:
        qualifiers = []
        if match := FIXED_EPS.fullmatch(self.algo):
            name = f"fixed eps = {match['eps']}"
        else:
            name = ALGO_NAMES[self.algo]
        if self.algo == "sac_eo":
            qualifiers.append("default")
        elif self.algo == "sac_eo_paper":
            qualifiers.append(
                "paper" if self.beta is None else f"paper, beta {self.beta:g}"
            )
        if self.overrides:
            qualifiers.append(
                ", ".join(
                    f"{key.removeprefix('sac.')}={value}"
                    for key, value in self.overrides
                )
            )
        return f"{name} ({'; '.join(qualifiers)})" if qualifiers else name

    @property
    def order(self) -> tuple:
        """SAC-EO default, SAC-EO paper by beta, SAC, BCO, fixed eps from the largest; each
        configuration's plain runs before its overridden ones."""
        if match := FIXED_EPS.fullmatch(self.algo):
            group, number = len(ALGOS), -float(match["eps"])
        else:
            group, number = ALGOS.index(self.algo), self.beta or 0.0
        return group, self.beta is not None, number, self.overrides

    def describe(self) -> str:
        """The variant as its CSV columns say it, for error messages."""
        text = f"algo {self.algo}"
        if self.beta is not None:
            text += f" beta {self.beta:g}"
        if self.overrides:
            text += " sac_overrides " + " ".join(f"{k}={v}" for k, v in self.overrides)
        return text


SAC = Variant("sac")


@dataclass
class TaskResults:
    task: str
    source: Path
    expert_return: float
    # variant -> seed -> step -> eval_return, variants in `Variant.order`, seeds and steps
    # ascending once read.
    curves: dict[Variant, dict[int, dict[int, float]]] = field(default_factory=dict)
    rows: int = 0


@dataclass(frozen=True)
class MeanCurve:
    steps: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    # standard error of the mean: std / sqrt(seeds), NaN with one seed.
    sem: np.ndarray
    seeds: int


@dataclass(frozen=True)
class Reached:
    """Steps to one threshold: of the mean curve, and of each seed (None: not reached), with
    each seed's last evaluated step."""

    mean_curve: int | None
    per_seed: tuple[int | None, ...]
    last_steps: tuple[int, ...]

    @property
    def seeds_reached(self) -> int:
        return sum(step is not None for step in self.per_seed)

    @property
    def median_seed(self) -> float | None:
        ordered = sorted(math.inf if step is None else step for step in self.per_seed)
        median = float(np.median(ordered))
        return None if math.isinf(median) else median

    @property
    def seed_mean(self) -> float:
        """Mean over seeds of the first step reaching it, a seed that never does counting as
        its last evaluated step (issue 16's accounting)."""
        return float(
            np.mean(
                [
                    last if step is None else step
                    for step, last in zip(self.per_seed, self.last_steps, strict=True)
                ]
            )
        )

    @property
    def censored(self) -> int:
        """Seeds that never reached it (counted at their last step in `seed_mean`)."""
        return len(self.per_seed) - self.seeds_reached


@dataclass(frozen=True)
class FinalReturn:
    step: int
    mean: float
    std: float | None
    seeds: int
    values: tuple[float, ...]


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


def _overrides(path: Path, line: int, text: str) -> tuple[tuple[str, str], ...]:
    pairs: dict[str, str] = {}
    for token in text.split():
        match = OVERRIDE.fullmatch(token)
        if match is None:
            raise ReportError(
                f"{path}:{line}: column sac_overrides: {token!r} is not sac.<name>=<value> "
                f"(the column: {text!r})"
            )
        if match["name"] in pairs:
            raise ReportError(
                f"{path}:{line}: column sac_overrides: {match['name']} twice ({text!r})"
            )
        pairs[match["name"]] = match["value"]
    return tuple(sorted(pairs.items()))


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
    has_overrides = "sac_overrides" in header
    results = None
    first_line: dict[tuple[Variant, int, int], int] = {}
    for row in reader:
        line = reader.line_num
        if None in row or any(row[c] is None for c in header):
            raise ReportError(
                f"{path}:{line}: {len(header)} columns expected, the row has another count"
            )
        if row["task"] != task:
            raise ReportError(
                f"{path}:{line}: column task: {row['task']!r}, this file is {task!r}'s"
            )
        algo = row["algo"]
        if algo not in ALGOS and not FIXED_EPS.fullmatch(algo):
            raise ReportError(
                f"{path}:{line}: column algo: {algo!r} is none of {', '.join(ALGOS)}, "
                "fixed_eps_<value>"
            )
        if algo == "sac_eo" and not has_overrides:
            raise ReportError(
                f"{path}:{line}: column algo: 'sac_eo' in a CSV without a sac_overrides column: "
                "such rows predate the scale-free default and ran the paper's rule; relabel "
                "them sac_eo_paper"
            )
        beta = None
        if algo == "sac_eo_paper" and row.get("beta"):
            beta = _number(path, line, "beta", row["beta"], float)
        overrides = (
            _overrides(path, line, row["sac_overrides"]) if has_overrides else ()
        )
        variant = Variant(algo, beta, overrides)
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
                f"{path}:{line}: {variant.describe()} seed {seed} step {step} again "
                f"(first on line {first_line[key]})"
            )
        first_line[key] = line
        results.curves.setdefault(variant, {}).setdefault(seed, {})[step] = eval_return
        results.rows += 1
    if results is None:
        raise ReportError(f"{path}: no rows after the header")
    results.curves = {
        variant: {seed: dict(sorted(c.items())) for seed, c in sorted(seeds.items())}
        for variant, seeds in sorted(
            results.curves.items(), key=lambda item: item[0].order
        )
    }
    return results


def common_steps(*variants: dict[int, dict[int, float]]) -> list[int]:
    """The evaluation steps every seed of every given variant has, ascending."""
    curves = [curve for seeds in variants for curve in seeds.values()]
    return sorted(set.intersection(*(set(curve) for curve in curves)))


def mean_curve(seeds: dict[int, dict[int, float]]) -> MeanCurve:
    """Mean, sample std and standard error over seeds at the steps every seed has (std 0 and
    standard error NaN with one seed)."""
    common = common_steps(seeds)
    values = np.array(
        [[curve[step] for step in common] for curve in seeds.values()]
    ).reshape(len(seeds), len(common))
    std = values.std(axis=0, ddof=1) if len(seeds) > 1 else np.zeros(len(common))
    return MeanCurve(
        np.array(common, dtype=np.int64),
        values.mean(axis=0),
        std,
        rl_stats.standard_error(values, axis=0),
        len(seeds),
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
        last_steps=tuple(max(c) for c in seeds.values()),
    )


def returns_at(seeds: dict[int, dict[int, float]], step: int) -> np.ndarray:
    return np.array([curve[step] for curve in seeds.values()], dtype=np.float64)


def final_return(seeds: dict[int, dict[int, float]]) -> FinalReturn | None:
    curve = mean_curve(seeds)
    if len(curve.steps) == 0:
        return None
    step = int(curve.steps[-1])
    return FinalReturn(
        step=step,
        mean=float(curve.mean[-1]),
        std=float(curve.std[-1]) if curve.seeds > 1 else None,
        seeds=curve.seeds,
        values=tuple(returns_at(seeds, step)),
    )


def bootstrap(statistic, *groups) -> rl_stats.Interval:
    return rl_stats.stratified_bootstrap_ci(statistic, *groups, seed=BOOTSTRAP_SEED)


@dataclass(frozen=True)
class Improvement:
    """P(variant > SAC) on the returns at `step`, the last step every seed of both has."""

    step: int
    seeds: int
    sac_seeds: int
    probability: rl_stats.Interval


def improvement_over_sac(results: TaskResults, variant: Variant) -> Improvement | None:
    if SAC not in results.curves or variant not in results.curves:
        return None
    ours, sac = results.curves[variant], results.curves[SAC]
    shared = common_steps(ours, sac)
    if not shared:
        return None
    step = shared[-1]
    probability = bootstrap(
        rl_stats.probability_of_improvement,
        [returns_at(ours, step)],
        [returns_at(sac, step)],
    )
    return Improvement(step, len(ours), len(sac), probability)


def format_steps(step: float | None) -> str:
    if step is None:
        return "NA"
    return f"{step / 1000:g}K"


def format_mean_steps(step: float | None, censored: int = 0) -> str:
    """A mean or median of steps, to 0.1K; "≥" when seeds that never got there count at
    their last step."""
    if step is None:
        return "NA"
    return f"{'≥' if censored else ''}{round(step / 1000, 1):g}K"


def format_interval(interval: rl_stats.Interval, digits: int, spread: bool) -> str:
    """`estimate [low, high]`; without a spread to resample (one seed per task) the interval
    is the estimate itself, so it is left out, saying why."""
    estimate = f"{interval.estimate:.{digits}f}"
    if not spread:
        return f"{estimate} (1 seed: no CI)"
    return f"{estimate} [{interval.low:.{digits}f}, {interval.high:.{digits}f}]"


def seed_mean_ratio(results: TaskResults, variant: Variant) -> float | None:
    """The variant's per-seed mean steps to 95% over SAC's (None without SAC)."""
    if SAC not in results.curves:
        return None
    threshold = THRESHOLDS[-1] * results.expert_return
    ours = steps_to(results.curves[variant], threshold).seed_mean
    return ours / steps_to(results.curves[SAC], threshold).seed_mean


def format_seed_mean_ratio(results: TaskResults, variant: Variant) -> str:
    """`seed_mean_ratio` to two decimals, "—" without SAC, marked by what its censored seeds
    make of it: "≥" when only the variant has seeds that never reached 95% (its true mean is
    later), "≤" when only SAC has, "~" when both have (the ratio bounds neither way)."""
    ratio = seed_mean_ratio(results, variant)
    if ratio is None:
        return "—"
    if variant == SAC:
        return f"{ratio:.2f}"
    threshold = THRESHOLDS[-1] * results.expert_return
    ours = steps_to(results.curves[variant], threshold).censored
    theirs = steps_to(results.curves[SAC], threshold).censored
    mark = {(True, False): "≥", (False, True): "≤", (True, True): "~"}.get(
        (ours > 0, theirs > 0), ""
    )
    return f"{mark}{ratio:.2f}"


def ratio_lines(results: TaskResults) -> list[str]:
    """Each SAC-EO variant's steps to 95% over SAC's, or why there is no ratio."""
    variants = [v for v in results.curves if v.is_sac_eo]
    if not variants or SAC not in results.curves:
        return ["SAC-EO / SAC steps to 95%: needs both algorithms."]
    return [ratio_line(results, variant) for variant in variants]


def ratio_line(results: TaskResults, variant: Variant) -> str:
    """Mean curves' steps to 95% and the per-seed means' (issue 16's accounting)."""
    threshold = THRESHOLDS[-1] * results.expert_return
    ours_reached = steps_to(results.curves[variant], threshold)
    sac_reached = steps_to(results.curves[SAC], threshold)
    ours, theirs = ours_reached.mean_curve, sac_reached.mean_curve
    sac_last = final_return(results.curves[SAC])
    name = variant.label
    head = f"{name} / SAC steps to 95% (mean curves): "
    if ours is not None and theirs is not None:
        line = f"{head}**{ours / theirs:.2f}** ({format_steps(ours)} / {format_steps(theirs)})."
    elif ours is not None and sac_last is not None:
        line = (
            f"{head}{name} at {format_steps(ours)}, SAC not within "
            f"{format_steps(sac_last.step)}, so the ratio is below **{ours / sac_last.step:.2f}**."
        )
    else:
        line = f"{head}NA ({name} did not reach 95%)."
    never = [
        f"{reached.censored} of {len(reached.per_seed)} {who}"
        for who, reached in ((name, ours_reached), ("SAC", sac_reached))
        if reached.censored
    ]
    line += (
        f" Per-seed means: **{format_seed_mean_ratio(results, variant)}** "
        f"({format_mean_steps(ours_reached.seed_mean, ours_reached.censored)} / "
        f"{format_mean_steps(sac_reached.seed_mean, sac_reached.censored)}"
    )
    if never:
        line += (
            f"; seeds that never reached it, counted at their last evaluated step: "
            f"{', '.join(never)}"
        )
    return line + ")."


def uneven_seeds_notes(results: TaskResults) -> list[str]:
    """A line per variant whose seeds were not all evaluated at the same steps."""
    notes = []
    for variant, seeds in results.curves.items():
        per_seed = {seed: len(curve) for seed, curve in seeds.items()}
        common = len(common_steps(seeds))
        if any(count != common for count in per_seed.values()):
            counts = ", ".join(
                f"seed {seed}: {count}" for seed, count in per_seed.items()
            )
            note = (
                f"Note: {variant.label}'s seeds have different evaluation steps ({counts}); "
                f"its mean curve and final return use the {common} steps all of them have."
            )
            notes += [note, ""]
    return notes


def steps_table(results: TaskResults) -> list[str]:
    expert = results.expert_return
    percents = [f"{int(t * 100)}%" for t in THRESHOLDS]
    lines = [
        "| algorithm | seeds | "
        + " | ".join(
            f"{p}: mean curve | {p}: seeds reached | {p}: median seed | {p}: seed mean"
            for p in percents
        )
        + f" | {percents[-1]}: seed mean / SAC's |",
        "|---|---:|" + "---:|---:|---:|---:|" * len(THRESHOLDS) + "---:|",
    ]
    for variant, seeds in results.curves.items():
        cells = [variant.label, str(len(seeds))]
        for fraction in THRESHOLDS:
            reached = steps_to(seeds, fraction * expert)
            cells += [
                format_steps(reached.mean_curve),
                f"{reached.seeds_reached}/{len(seeds)}",
                format_mean_steps(reached.median_seed),
                format_mean_steps(reached.seed_mean, reached.censored),
            ]
        cells.append(format_seed_mean_ratio(results, variant))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def final_table(results: TaskResults) -> list[str]:
    lines = [
        "| algorithm | seeds | at step | mean ± std | mean [95% CI] | IQM [95% CI] |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for variant, seeds in results.curves.items():
        final = final_return(seeds)
        if final is None:
            lines.append(
                f"| {variant.label} | {len(seeds)} | NA (no step all seeds have) | NA | NA | NA |"
            )
            continue
        spread = "" if final.std is None else f" ± {final.std:.1f}"
        values = [np.array(final.values)]
        mean = format_interval(
            bootstrap(rl_stats.aggregate_mean, values), 1, final.seeds > 1
        )
        iqm = format_interval(
            bootstrap(rl_stats.aggregate_iqm, values), 1, final.seeds > 1
        )
        lines.append(
            f"| {variant.label} | {final.seeds} | {format_steps(final.step)} | "
            f"{final.mean:.1f}{spread} | {mean} | {iqm} |"
        )
    return lines


def improvement_table(results: TaskResults) -> list[str]:
    variants = [v for v in results.curves if v != SAC]
    if SAC not in results.curves or not variants:
        return ["Probability of improvement over SAC: needs SAC and another algorithm."]
    lines = [
        "| algorithm | at step | seeds (it / SAC) | P(it > SAC) [95% CI] |",
        "|---|---:|---:|---:|",
    ]
    for variant in variants:
        found = improvement_over_sac(results, variant)
        if found is None:
            lines.append(f"| {variant.label} | NA (no step both have) | | NA |")
            continue
        spread = max(found.seeds, found.sac_seeds) > 1
        lines.append(
            f"| {variant.label} | {format_steps(found.step)} | {found.seeds} / {found.sac_seeds} | "
            f"{format_interval(found.probability, 2, spread)} |"
        )
    return lines


DEFAULT = Variant("sac_eo")


@dataclass(frozen=True)
class AgainstDefault:
    """An ablation of the default (`sac_eo` with overrides) against the default's own runs, on
    the evaluation steps every seed of both has: each seed's mean return over those steps (the
    area under its curve over their span, so it counts speed as well as the end) and its
    return at the last of them."""

    steps: tuple[int, ...]
    seeds: int
    default_seeds: int
    area: rl_stats.Interval
    default_area: rl_stats.Interval
    default_beats_area: rl_stats.Interval
    default_beats_final: rl_stats.Interval


def mean_over_steps(seeds: dict[int, dict[int, float]], steps: list[int]) -> np.ndarray:
    return np.array(
        [np.mean([curve[step] for step in steps]) for curve in seeds.values()],
        dtype=np.float64,
    )


def against_default(results: TaskResults, variant: Variant) -> AgainstDefault | None:
    if DEFAULT not in results.curves or variant not in results.curves:
        return None
    ours, default = results.curves[variant], results.curves[DEFAULT]
    shared = common_steps(ours, default)
    if not shared:
        return None
    area, default_area = mean_over_steps(ours, shared), mean_over_steps(default, shared)
    final, default_final = returns_at(ours, shared[-1]), returns_at(default, shared[-1])
    return AgainstDefault(
        steps=tuple(shared),
        seeds=len(ours),
        default_seeds=len(default),
        area=bootstrap(rl_stats.aggregate_mean, [area]),
        default_area=bootstrap(rl_stats.aggregate_mean, [default_area]),
        default_beats_area=bootstrap(
            rl_stats.probability_of_improvement, [default_area], [area]
        ),
        default_beats_final=bootstrap(
            rl_stats.probability_of_improvement, [default_final], [final]
        ),
    )


def ablation_table(results: TaskResults) -> list[str]:
    """One row per variant of the default with overrides (an ablation: a component set back),
    or nothing when the task has none or no runs of the default."""
    ablations = [v for v in results.curves if v.algo == "sac_eo" and v.overrides]
    if not ablations or DEFAULT not in results.curves:
        return []
    lines = [
        "",
        "### Ablations: the default with one setting changed, against the default's runs",
        "",
        (
            "| variant | seeds (it / default) | steps | mean over steps [95% CI] | the default's "
            "| P(default > it), mean over steps | P(default > it), last step |"
        ),
        "|---|---:|---|---:|---:|---:|---:|",
    ]
    return [*lines, *(ablation_row(v, against_default(results, v)) for v in ablations)]


def ablation_row(variant: Variant, found: AgainstDefault | None) -> str:
    if found is None:
        return f"| {variant.label} | | NA (no step both have) | | | | |"
    spread = max(found.seeds, found.default_seeds) > 1
    return (
        f"| {variant.label} | {found.seeds} / {found.default_seeds} | "
        f"{format_steps(found.steps[0])}-{format_steps(found.steps[-1])} | "
        f"{format_interval(found.area, 1, found.seeds > 1)} | "
        f"{format_interval(found.default_area, 1, found.default_seeds > 1)} | "
        f"{format_interval(found.default_beats_area, 2, spread)} | "
        f"{format_interval(found.default_beats_final, 2, spread)} |"
    )


def task_tables(results: TaskResults) -> str:
    """The task's tables and ratios, as markdown (headed at level 3)."""
    expert = results.expert_return
    lines = [
        (
            f"Expert return {expert:.1f} (75%: {0.75 * expert:.1f}, 95%: {0.95 * expert:.1f}); "
            f"`{results.source.name}`, {results.rows} evaluations."
        ),
        "",
        "### Environment steps to 75% and 95% of the expert return (like Table II)",
        "",
        *steps_table(results),
        "",
        *uneven_seeds_notes(results),
        *(line for ratio in ratio_lines(results) for line in (ratio, "")),
        "### Final return (like Table III), with 95% stratified-bootstrap CIs",
        "",
        *final_table(results),
        "",
        "### Probability of improvement over SAC (final returns)",
        "",
        *improvement_table(results),
        *ablation_table(results),
    ]
    return "\n".join(lines) + "\n"


DEFINITIONS = """\
Mean curve: per evaluation step that every seed of the variant has, the mean eval return over seeds
(each evaluation the mean of the deterministic episodes the harness ran); the plots shade one
standard error of that mean (sample standard deviation, ddof 1, over sqrt(seeds); no band with one
seed), not ± std.

Steps to X%: the first evaluation step where the mean curve reaches X% of the expert return, NA if
it never does; "seeds reached": how many seeds' own curves reach it; "median seed": the median over
all seeds of each seed's first step, a seed that never reaches it counting as later than any (so NA
when fewer than half of the seeds reach it); "seed mean": the mean over seeds of each seed's first
step, a seed that never reaches it counting as its last evaluated step (marked "≥": the true mean
is at least that), and "seed mean / SAC's" that mean over SAC's (the ratio of issue 16's bar; "≥"
when only the variant has seeds that never reached 95 %, "≤" when only SAC has, "~" when both have,
so that the ratio bounds neither way).

Final return: at the last step every seed has; mean ± sample standard deviation (no ± with one
seed), then the mean and the interquartile mean (IQM: the mean of the middle 50 % of the seeds'
returns, scipy.stats.trim_mean(x, 0.25)) with 95 % percentile bootstrap confidence intervals (2000
resamples of the seeds with replacement, a seeded generator, so the same CSV gives the same
interval); with one seed there is nothing to resample, so no CI.

Probability of improvement P(it > SAC): the chance that a run of the variant ends above a run of
SAC, the Mann-Whitney U / (n m) of the returns at the last step every seed of both has (a tie
counting one half), with its bootstrap CI (both sets of seeds resampled). SAC is SAC at its own
defaults (`sac`, no `sac_overrides`).

Ablations: each variant of the default with `sac_overrides` against the default's own runs (`sac_eo`,
none), on the evaluation steps every seed of both has; "mean over steps" is each seed's mean
return over them (its curve's area over their span, so a variant that gets there later scores
lower even when both end level), its mean over seeds with a bootstrap CI, and P(default > it)
the probability of improvement of the default over the variant, on that per-seed mean and on the
returns at the last of those steps.

Across tasks (the index): scores are expert-normalized (return / expert return) at the last step
every seed of the variant and of SAC has on that task, pooled over the tasks where both have runs;
IQM of the pooled scores, mean = the mean over tasks of each task's mean, P(it > SAC) averaged over
tasks, and the bootstrap is stratified (seeds resampled within each task, independently per task),
as in rliable (Agarwal et al. 2021, "Deep RL at the edge of the statistical precipice"); the
estimators are `tests/bench/rl_stats.py`.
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
    for variant, seeds in results.curves.items():
        curve = mean_curve(seeds)
        label = f"{variant.label} ({curve.seeds} seed{'s' if curve.seeds > 1 else ''})"
        (line,) = axes.plot(curve.steps, curve.mean, label=label, linewidth=1.8)
        if curve.seeds > 1:
            axes.fill_between(
                curve.steps,
                curve.mean - curve.sem,
                curve.mean + curve.sem,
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
    axes.set_title(
        f"{results.task}: eval return, mean over seeds ± one standard error (shaded)"
    )
    axes.xaxis.set_major_formatter(FuncFormatter(lambda x, _: format_steps(x)))
    axes.set_xlabel("environment steps")
    axes.set_ylabel("eval return")
    axes.grid(alpha=0.3)
    # Below the axes, so that no curve hides behind it (labels with overrides are long).
    entries = len(results.curves) + 1
    axes.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, -0.13),
        ncol=1 if entries <= 2 else 2,
        fontsize=8,
        title="mean over seeds ± one standard error",
        title_fontsize=8,
        frameon=False,
    )
    figure.tight_layout()
    figure.savefig(png, format="png")
    plt.close(figure)


def table_ii(tasks: list[TaskResults]) -> list[str]:
    """Every task's variants: steps to 75% / 95% (mean curves) beside the paper's Table II."""
    lines = [
        (
            "| task | algorithm | seeds | budget | 75%: ours | 75%: paper | 95%: ours | 95%: paper "
            "| 95%: seed mean | 95%: seed mean / SAC's |"
        ),
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for results in tasks:
        expert = results.expert_return
        paper = PAPER_TABLE_II.get(results.task, {})
        for variant, seeds in results.curves.items():
            final = final_return(seeds)
            # The paper's row for the variant's algorithm: SAC-EO's for every SAC-EO variant.
            theirs = paper.get("sac_eo" if variant.is_sac_eo else variant.algo)
            cells = [
                results.task,
                variant.label,
                str(len(seeds)),
                "NA" if final is None else format_steps(final.step),
            ]
            for index, fraction in enumerate(THRESHOLDS):
                cells += [
                    format_steps(steps_to(seeds, fraction * expert).mean_curve),
                    "—" if theirs is None else format_steps(theirs[index]),
                ]
            reached = steps_to(seeds, THRESHOLDS[-1] * expert)
            cells += [
                format_mean_steps(reached.seed_mean, reached.censored),
                format_seed_mean_ratio(results, variant),
            ]
            lines.append("| " + " | ".join(cells) + " |")
    return lines


@dataclass(frozen=True)
class Aggregate:
    """One variant's expert-normalized final scores over the tasks where it and SAC both ran."""

    variant: Variant
    tasks: tuple[str, ...]
    runs: int
    sac_runs: int
    # Whether some task has two runs or more to resample (else every interval is a point).
    spread: bool
    sac_spread: bool
    iqm: rl_stats.Interval
    mean: rl_stats.Interval
    sac_iqm: rl_stats.Interval
    sac_mean: rl_stats.Interval
    improvement: rl_stats.Interval


def aggregates(tasks: list[TaskResults]) -> tuple[list[Aggregate], list[str]]:
    """Each non-SAC variant's aggregate, and a line per (task, variant) left out for want of a
    step that every seed of it and of SAC has."""
    variants = sorted(
        {v for results in tasks for v in results.curves if v != SAC},
        key=lambda v: v.order,
    )
    found, skipped = [], []
    for variant in variants:
        names, ours, sac = [], [], []
        for results in tasks:
            if variant not in results.curves or SAC not in results.curves:
                continue
            shared = common_steps(results.curves[variant], results.curves[SAC])
            if not shared:
                skipped.append(
                    f"{results.task}: {variant.label} and SAC have no evaluation step that "
                    "every seed of both has; left out of its aggregate."
                )
                continue
            step, expert = shared[-1], results.expert_return
            names.append(results.task)
            ours.append(returns_at(results.curves[variant], step) / expert)
            sac.append(returns_at(results.curves[SAC], step) / expert)
        if not names:
            continue
        found.append(
            Aggregate(
                variant,
                tuple(names),
                sum(len(x) for x in ours),
                sum(len(y) for y in sac),
                any(len(x) > 1 for x in ours),
                any(len(y) > 1 for y in sac),
                bootstrap(rl_stats.aggregate_iqm, ours),
                bootstrap(rl_stats.aggregate_mean, ours),
                bootstrap(rl_stats.aggregate_iqm, sac),
                bootstrap(rl_stats.aggregate_mean, sac),
                bootstrap(rl_stats.probability_of_improvement, ours, sac),
            )
        )
    return found, skipped


def aggregate_table(tasks: list[TaskResults]) -> list[str]:
    found, skipped = aggregates(tasks)
    if not found:
        return ["No variant shares a task with SAC: no aggregate statistics.", ""]
    lines = [
        (
            "| algorithm | tasks | runs (it / SAC) | IQM [95% CI] | SAC's IQM, same tasks "
            "| mean [95% CI] | SAC's mean, same tasks | P(it > SAC) [95% CI] |"
        ),
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for row in found:
        ours, theirs = row.spread, row.sac_spread
        lines.append(
            f"| {row.variant.label} | {', '.join(row.tasks)} | {row.runs} / {row.sac_runs} | "
            f"{format_interval(row.iqm, 2, ours)} | {format_interval(row.sac_iqm, 2, theirs)} | "
            f"{format_interval(row.mean, 2, ours)} | {format_interval(row.sac_mean, 2, theirs)} | "
            f"{format_interval(row.improvement, 2, ours or theirs)} |"
        )
    lines.append("")
    lines += [line for note in skipped for line in (note, "")]
    return lines


INDEX_INTRO = """\
# Learning benchmark results

Generated by `tests/bench/report.py` from the CSVs in this folder (edits here are overwritten; put
notes in `notes.md`). Every ratio and probability of improvement is against SAC at its own
defaults; the definitions are at the end.
"""

INDEX_SOURCES = """\
## The raw results, and regenerating this report

One CSV per task, one row per evaluation: columns `task,algo,seed,step,eval_return,expert_return`
and the run's settings; of those the report reads `beta` (the paper rule's, for `sac_eo_paper`)
and `sac_overrides` (the run's `sac.*` parameters beyond the algorithm's own, empty for its plain
configuration). One variant per (algo, beta for `sac_eo_paper`, `sac_overrides`). Algorithms:
SAC-EO (default): the learner's default configuration (`sac_eo`); SAC-EO (paper, beta X): the
paper's Algorithm 1 exactly (`sac_eo_paper`); SAC: no expert term; modified BCO: the paper's rule
with beta = 0; fixed eps: the paper's fixed-eps ablation. A variant with overrides is labelled
with them (without their `sac.` prefix).

Regenerate (needs matplotlib and scipy: `scripts/setup-venv results`):

```sh
.venv/bin/python tests/bench/report.py                  # every docs/results/*.csv
.venv/bin/python tests/bench/report.py walker-stand     # one task's .md and .png, and this index
```
"""


def index_markdown(tasks: list[TaskResults], has_notes: bool) -> str:
    parts = [INDEX_INTRO]
    if not tasks:
        parts.append("No results yet: no `<task>.csv` in this folder.\n")
    else:
        parts.append(
            "## Steps to 75% and 95% of the expert return, beside the paper's Table II\n\n"
            "Ours: the mean curve's first evaluation step at 75% / 95% of this task's expert\n"
            "(NA: not within the budget, the last step every seed has); the paper's: its Table\n"
            "II (5 seeds, its own experts; its NA: not within 1M steps), its SAC-EO's numbers\n"
            "beside every SAC-EO variant, — where the paper does not have the task or the\n"
            "algorithm. The last two columns: the per-seed accounting of issue 16's bar (see\n"
            "the definitions).\n\n" + "\n".join(table_ii(tasks)) + "\n"
        )
        parts.append(
            "## Aggregate over tasks: expert-normalized final returns\n\n"
            "Return / expert return at the last step every seed of the variant and of SAC has,\n"
            "over the tasks where both ran; 95% stratified-bootstrap CIs (seeds resampled within\n"
            "each task); SAC's columns are over the same tasks as the variant's.\n\n"
            + "\n".join(aggregate_table(tasks))
        )
        parts.append(
            "## Learning curves (mean over seeds ± one standard error)\n\n"
            + "\n".join(f"![{results.task}]({results.task}.png)\n" for results in tasks)
        )
    if has_notes:
        parts.append(
            "## Notes\n\nWhat each configuration gave and why, dated, negative results included: "
            "[notes.md](notes.md).\n"
        )
    if tasks:
        parts.append(
            "## Per task\n\nSteps to 75% / 95% per seed, final returns with confidence intervals, "
            "the probability of improvement over SAC:\n\n"
            + "\n".join(f"- [{results.task}]({results.task}.md)" for results in tasks)
            + "\n"
        )
    parts.append(INDEX_SOURCES)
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
    index.write_text(index_markdown(every, notes.is_file()))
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
