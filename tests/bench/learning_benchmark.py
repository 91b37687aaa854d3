"""The learning benchmark of issue 5: SAC-EO against SAC and modified BCO on one task, through the
real pipeline (the MuJoCo bridge and the learner node over DDS on loopback), N seeds each.

One run per (algo, seed) and per process pair, single-threaded by default, each in its own run
directory under ``--runs`` (default ``runs/benchmark/<task>/<algo>-s<seed>``). A run evaluates
every ``--eval-interval`` learned steps with ``--eval-episodes`` deterministic episodes (the
learner's evaluation rounds, its ``evals.csv``). When a run finishes, its evaluations are appended
to ``docs/results/<task>.csv`` (``task,algo,seed,step,eval_return,expert_return`` and the run's
settings; ``step`` is the round's due step, ``learned_steps`` the steps learned when it began,
a few more in a run resumed mid-episode), and the run is marked done. Stop it at any time (Ctrl-C: every learner writes its
checkpoint): the same command continues, skipping done runs and resuming the others from their
checkpoints. ``--jobs`` runs several at once, each on its own DDS domain: the first of
``--first-domain`` (60 by default; the project's tests use 10-49) and the 19 after it that no other
pair on this machine holds, benchmark invocations side by side included (a lock file per domain).

    scripts/benchmark walker-stand --algos sac_eo,sac,bco --seeds 0,1,2 --steps 60000 --jobs 2

Algorithms: ``sac_eo`` (the learner's default configuration: the scale-free rule), ``sac_eo_paper``
(Algorithm 1 exactly: ``sac.rule:=paper`` with ``--beta``), ``sac`` (no expert term), ``bco``
(the paper's rule with beta = 0: modified BCO), ``fixed_eps_<value>`` (the paper's fixed-eps
ablation). Each result row records ``sac_overrides``: the ``sac.*`` parameters the run set besides
the algorithm's own, its seed, threads and batch size (those have columns or do not change
results), so an ablation's rows (``-p sac.model_batches:=shared``) never pass for the default's.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import fcntl
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
ACTION_TIMEOUT_S = 30
# A pair whose learner counts no new step or update for this long is restarted from its
# checkpoint: after a stall longer than the DDS lease (a paused machine) the bridge and learner
# can stay unmatched. An evaluation round or a model fit takes well under this.
STALL_S = 180
MAX_RESTARTS = 5
# Two pairs on one DDS domain take each other's EnvSpecs, transitions and actions (same topics;
# walker-stand and walker-walk even have the same sizes), so every pair holds its domain's lock.
DOMAIN_LOCKS = Path(tempfile.gettempdir()) / "sac_eo-benchmark-domains"
DOMAINS_TRIED = 20
RESULT_COLUMNS = [
    "task",
    "algo",
    "seed",
    "step",
    "eval_return",
    "expert_return",
    "eval_std",
    "eps_k",
    "delta_max",
    "beta",
    "batch_size",
    "eval_episodes",
    "learned_steps",
    "sac_overrides",
]
# sac.* parameters that are run settings, not configuration: never sac_overrides.
NOT_OVERRIDES = {"sac.seed", "sac.threads", "sac.batch_size"}


@dataclass(frozen=True)
class Settings:
    task: str
    steps: int
    beta: float
    batch_size: int
    eval_interval: int
    eval_episodes: int
    threads: int
    learner: Path
    first_domain: int
    stall_s: float
    extra_parameters: tuple[tuple[str, str], ...]
    runs: Path
    results: Path
    expert_bag: Path
    expert_mapping: Path


@dataclass(frozen=True)
class Run:
    algo: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.algo}-s{self.seed}"


def algo_parameters(algo: str, beta: float) -> dict[str, str]:
    """The learner's sac.* parameters that make `algo`."""
    if algo == "sac":
        return {"sac.expert_weighting": "sac"}
    if algo == "sac_eo":
        return {}
    if algo == "sac_eo_paper":
        return {"sac.rule": "paper", "sac.beta": repr(float(beta))}
    if algo == "bco":
        return {"sac.rule": "paper", "sac.beta": "0.0"}
    if algo.startswith("fixed_eps_"):
        value = algo.removeprefix("fixed_eps_")
        try:
            eps = float(value)
        except ValueError:
            raise SystemExit(
                f"benchmark: algo {algo}: {value!r} is not a number"
            ) from None
        if not 0.0 <= eps <= 1.0:
            raise SystemExit(f"benchmark: algo {algo}: eps {eps} is not in [0, 1]")
        return {
            "sac.rule": "paper",
            "sac.expert_weighting": "fixed",
            "sac.fixed_eps": repr(eps),
        }
    raise SystemExit(
        f"benchmark: unknown algo {algo!r} (sac_eo, sac_eo_paper, sac, bco, fixed_eps_<value>)"
    )


def sac_overrides(settings: Settings, algo: str) -> str:
    """The run's sac.* parameters beyond the algorithm's own (see the module's docstring), as
    sorted ``name=value`` pairs joined by spaces; empty for the algorithm as it is."""
    own = algo_parameters(algo, settings.beta)
    extra = {
        name: value
        for name, value in settings.extra_parameters
        if name.startswith("sac.")
        and name not in NOT_OVERRIDES
        and own.get(name) != value
    }
    return " ".join(f"{name}={value}" for name, value in sorted(extra.items()))


def recorded_beta(settings: Settings, algo: str) -> str:
    """beta where the run set it: the paper rule's --beta, or a `sac.beta` given to the
    default (scale-free) rule; empty where the run used the rule's own (the learner's default,
    `nodes/sac_eo/README.md`) or no adaptive eps_k ran."""
    given = dict(settings.extra_parameters).get("sac.beta")
    if algo == "sac_eo":
        return given or ""
    if algo == "sac_eo_paper":
        return given if given is not None else repr(float(settings.beta))
    return ""


def expert_return(bag: Path) -> float:
    """The mean return of the bag's expert episodes (its metadata's sac_eo.expert_returns)."""
    from ruamel.yaml import YAML

    metadata = YAML(typ="safe").load((bag / "metadata.yaml").read_text())
    custom = metadata["rosbag2_bagfile_information"].get("custom_data") or {}
    returns = json.loads(custom.get("sac_eo.expert_returns", "[]"))
    if not returns:
        raise SystemExit(
            f"benchmark: {bag}/metadata.yaml records no sac_eo.expert_returns"
        )
    return sum(returns) / len(returns)


def learner_command(
    settings: Settings, run: Run, run_dir: Path, domain: int
) -> list[str]:
    learner_dir = run_dir / "learner"
    command = [str(settings.learner)]
    if (learner_dir / "params.yaml").is_file():
        command += ["--resume", str(learner_dir)]
    parameters = {
        "domain_id": str(domain),
        "run_dir": str(learner_dir),
        "max_env_steps": str(settings.steps),
        "eval_interval_steps": str(settings.eval_interval),
        "eval_episodes": str(settings.eval_episodes),
        "checkpoint_interval_steps": str(settings.eval_interval),
        "status_rate_hz": "0.2",
        "sac.seed": str(run.seed),
        "sac.batch_size": str(settings.batch_size),
        "sac.threads": str(settings.threads),
        **algo_parameters(run.algo, settings.beta),
    }
    parameters.update(settings.extra_parameters)
    if run.algo != "sac":
        parameters["expert_bag"] = str(settings.expert_bag)
        parameters["expert_mapping"] = str(settings.expert_mapping)
    command.append("--ros-args")
    for name, value in parameters.items():
        command += ["-p", f"{name}:={value}"]
    return command


class Progress:
    """Watches a learner's metrics.csv (a row per status) for new steps or updates."""

    def __init__(self, metrics: Path) -> None:
        self.metrics = metrics
        self.last: tuple[str, str] | None = None
        self.since = time.monotonic()
        # (column count, env_steps index, updates index), once the header is there.
        self.columns: tuple[int, int, int] | None = None

    def stalled_for(self) -> float:
        now = time.monotonic()
        counters = self.counters()
        if counters != self.last:
            self.last, self.since = counters, now
        return now - self.since

    def counters(self) -> tuple[str, str] | None:
        """(env_steps, updates) of the last row; only the file's tail is read."""
        try:
            with self.metrics.open("rb") as file:
                if self.columns is None:
                    header = next(
                        csv.reader([file.readline().decode(errors="replace")]), []
                    )
                    if "env_steps" not in header or "updates" not in header:
                        return None
                    self.columns = (
                        len(header),
                        header.index("env_steps"),
                        header.index("updates"),
                    )
                file.seek(0, os.SEEK_END)
                file.seek(max(0, file.tell() - 4096))
                lines = file.read().decode(errors="replace").splitlines()
        except OSError:
            return None
        width, steps, updates = self.columns
        row = next(csv.reader(lines[-1:]), [])
        if len(row) != width or len(lines) < 2:
            return None
        return row[steps], row[updates]


def say(line: str) -> None:
    """One line on stdout in one write: the runs' threads print side by side."""
    sys.stdout.write(f"{line}\n")
    sys.stdout.flush()


class NoFreeDomain(Exception):
    pass


@contextlib.contextmanager
def reserved_domain(first: int) -> Iterator[int]:
    """The first DDS domain from ``first`` on that no other pair on this machine holds, held
    (an exclusive lock on its file in DOMAIN_LOCKS, freed when the process ends) until exit."""
    DOMAIN_LOCKS.mkdir(exist_ok=True)
    end = min(first + DOMAINS_TRIED, 233)
    for domain in range(first, end):
        lock = os.open(DOMAIN_LOCKS / f"{domain}.lock", os.O_RDONLY | os.O_CREAT, 0o666)
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(lock)
            continue
        try:
            yield domain
        finally:
            os.close(lock)
        return
    raise NoFreeDomain(
        f"found DDS domains {first}..{end - 1} all held by other pairs on "
        f"this machine (lock files in {DOMAIN_LOCKS}; pass another --first-domain)"
    )


class Benchmark:
    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.expert = expert_return(settings.expert_bag)
        self.stopping = threading.Event()
        self.lock = threading.Lock()
        self.children: set[subprocess.Popen] = set()
        self.failures: list[str] = []

    def results_file(self) -> Path:
        return self.settings.results / f"{self.settings.task}.csv"

    def recorded(self) -> set[tuple[str, int, str]]:
        """(algo, seed, sac_overrides) of every run the results file holds."""
        path = self.results_file()
        if not path.is_file():
            return set()
        with path.open(newline="") as file:
            reader = csv.DictReader(file)
            if reader.fieldnames != RESULT_COLUMNS:
                raise SystemExit(
                    f"benchmark: {path} has columns {reader.fieldnames}, this harness writes "
                    f"{RESULT_COLUMNS}: migrate it (or pass another --results)"
                )
            return {
                (row["algo"], int(row["seed"]), row["sac_overrides"]) for row in reader
            }

    def append_results(self, run: Run, run_dir: Path) -> int:
        evaluations = run_dir / "learner" / "evals.csv"
        with evaluations.open(newline="") as file:
            rounds = list(csv.DictReader(file))
        path = self.results_file()
        interval = self.settings.eval_interval
        overrides = sac_overrides(self.settings, run.algo)
        with self.lock:
            if (run.algo, run.seed, overrides) in self.recorded():
                return 0
            new_file = not path.is_file()
            path.parent.mkdir(parents=True, exist_ok=True)
            with path.open("a", newline="") as file:
                writer = csv.DictWriter(file, RESULT_COLUMNS)
                if new_file:
                    writer.writeheader()
                for row in rounds:
                    writer.writerow(
                        {
                            "task": self.settings.task,
                            "algo": run.algo,
                            "seed": run.seed,
                            # The round's due step: a run resumed mid-episode
                            # evaluates a few steps later (learned_steps), and the seeds'
                            # curves must share their x values.
                            "step": interval * (int(row["env_steps"]) // interval),
                            "learned_steps": row["env_steps"],
                            "eval_return": row["eval_return"],
                            "expert_return": f"{self.expert:.4f}",
                            "eval_std": row["eval_std"],
                            "eps_k": row["eps_k"],
                            "delta_max": row["delta_max"],
                            "beta": recorded_beta(self.settings, run.algo),
                            "batch_size": self.settings.batch_size,
                            "eval_episodes": row["episodes"],
                            "sac_overrides": overrides,
                        }
                    )
        return len(rounds)

    def spawn(self, command: list[str], log: Path) -> subprocess.Popen:
        with log.open("a") as out:
            child = subprocess.Popen(
                command,
                cwd=REPO_ROOT,
                stdout=out,
                stderr=subprocess.STDOUT,
                env={**os.environ, "MUJOCO_GL": "disable"},
                start_new_session=True,
            )
        with self.lock:
            self.children.add(child)
        return child

    def finish(self, child: subprocess.Popen, sig: int, timeout: float) -> int:
        if child.poll() is None:
            child.send_signal(sig)
        try:
            code = child.wait(timeout)
        except subprocess.TimeoutExpired:
            child.kill()
            code = child.wait()
        with self.lock:
            self.children.discard(child)
        return code

    def run_one(self, run: Run) -> None:
        settings = self.settings
        run_dir = settings.runs / settings.task / run.name
        if (run_dir / "done").is_file():
            say(f"[{run.name}] done earlier, skipped")
            return
        run_dir.mkdir(parents=True, exist_ok=True)
        started = time.monotonic()
        try:
            with reserved_domain(settings.first_domain) as domain:
                outcome = self.run_restarting_stalls(run, run_dir, domain)
        except NoFreeDomain as busy:
            outcome = str(busy)
        minutes = (time.monotonic() - started) / 60
        if outcome == "stopped":
            say(f"[{run.name}] stopped after {minutes:.1f} min (resumable)")
            return
        if outcome != "finished":
            message = (
                f"[{run.name}] {outcome} after {minutes:.1f} min (resumable): see "
                f"{run_dir / 'learner.log'} and {run_dir / 'bridge.log'}"
            )
            say(message)
            with self.lock:
                self.failures.append(message)
            return
        rows = self.append_results(run, run_dir)
        (run_dir / "done").write_text(f"{time.time()}\n")
        say(
            f"[{run.name}] finished in {minutes:.1f} min, {rows} evaluations appended to "
            f"{self.results_file()}"
        )

    def run_restarting_stalls(self, run: Run, run_dir: Path, domain: int) -> str:
        for attempt in range(MAX_RESTARTS + 1):
            outcome = self.run_pair(run, run_dir, domain)
            if outcome != "stalled":
                return outcome
            say(
                f"[{run.name}] no progress for {self.settings.stall_s:.0f} s: restarting the "
                f"bridge and the learner from its checkpoint ({attempt + 1} of {MAX_RESTARTS})"
            )
        return outcome

    def run_pair(self, run: Run, run_dir: Path, domain: int) -> str:
        """One bridge + learner pair until the learner finishes: "finished", "stopped" (by us),
        "stalled" (no progress for stall_s) or what failed."""
        bridge = self.spawn(
            [
                sys.executable,
                "-m",
                "sim_bridge",
                "--task",
                self.settings.task,
                "--seed",
                str(run.seed),
                "--domain-id",
                str(domain),
                # Algorithm 1's env waits while the learner trains its models (seconds once
                # D^m is large) instead of stepping on with a fallback action; an action lost
                # on the way still ends in a fallback step.
                "--action-timeout",
                str(ACTION_TIMEOUT_S),
            ],
            run_dir / "bridge.log",
        )
        command = learner_command(self.settings, run, run_dir, domain)
        say(
            f"[{run.name}] {'resuming' if '--resume' in command else 'starting'} on domain "
            f"{domain}: {run_dir}"
        )
        learner = self.spawn(command, run_dir / "learner.log")
        progress = Progress(run_dir / "learner" / "metrics.csv")
        stalled = False
        while learner.poll() is None and bridge.poll() is None:
            if self.stopping.wait(1.0):
                break
            if progress.stalled_for() >= self.settings.stall_s:
                stalled = True
                break
        bridge_died = bridge.poll() is not None and learner.poll() is None
        code = self.finish(learner, signal.SIGTERM, 120)
        self.finish(bridge, signal.SIGINT, 20)
        if self.stopping.is_set():
            return "stopped"
        if stalled and code == 0:
            return "stalled"
        if bridge_died:
            return f"the bridge exited ({bridge.returncode})"
        if code != 0:
            return f"learner exit {code}"
        return "finished"

    def run_all(self, runs: list[Run], jobs: int) -> None:
        queue = list(runs)
        queue_lock = threading.Lock()

        def worker() -> None:
            while not self.stopping.is_set():
                with queue_lock:
                    if not queue:
                        return
                    run = queue.pop(0)
                self.run_one(run)

        threads = [threading.Thread(target=worker) for _ in range(jobs)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()

    def stop(self, *_: object) -> None:
        self.stopping.set()


def build_learner() -> Path:
    subprocess.run(
        [
            "cargo",
            "build",
            "--release",
            "--locked",
            "-p",
            "sac_eo_nodes",
            "--bin",
            "learner",
        ],
        cwd=REPO_ROOT,
        check=True,
    )
    metadata = subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps"],
        cwd=REPO_ROOT,
        check=True,
        capture_output=True,
        text=True,
    )
    return Path(json.loads(metadata.stdout)["target_directory"]) / "release" / "learner"


def parse_parameter(text: str) -> tuple[str, str]:
    name, separator, value = text.partition(":=")
    if not separator or not name:
        raise SystemExit(f"benchmark: --param {text!r} is not NAME:=VALUE")
    return name, value


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawTextHelpFormatter,
    )
    parser.add_argument("task", help="a task with an expert bag in bags/experts/")
    parser.add_argument("--algos", default="sac_eo,sac,bco")
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated seeds")
    parser.add_argument(
        "--steps", type=int, default=60000, help="learned env steps per run"
    )
    parser.add_argument(
        "--beta",
        type=float,
        default=100.0,
        help="beta of sac_eo_paper (the paper's rule)",
    )
    parser.add_argument("--batch-size", type=int, default=256, help="replay mini-batch")
    parser.add_argument("--eval-interval", type=int, default=5000)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1, help="threads per learner")
    parser.add_argument("--jobs", type=int, default=1, help="runs at once")
    parser.add_argument(
        "--first-domain",
        type=int,
        default=60,
        help="first DDS domain to try (each pair takes the first free one of 20)",
    )
    parser.add_argument(
        "--stall-seconds",
        type=float,
        default=STALL_S,
        help="restart a pair whose learner counts no step or update for this long",
    )
    parser.add_argument(
        "-p",
        "--param",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="another learner parameter for every run (e.g. sac.hidden:=128), recorded in\n"
        "each run's params.yaml",
    )
    parser.add_argument("--runs", type=Path, default=REPO_ROOT / "runs" / "benchmark")
    parser.add_argument("--results", type=Path, default=REPO_ROOT / "docs" / "results")
    parser.add_argument(
        "--learner", type=Path, help="learner binary (default: build it)"
    )
    parser.add_argument(
        "--no-report", action="store_true", help="skip tests/bench/report.py"
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    bag = REPO_ROOT / "bags" / "experts" / args.task
    mapping = REPO_ROOT / "bags" / "experts" / f"{args.task}.map.toml"
    if not (bag / "metadata.yaml").is_file() or not mapping.is_file():
        raise SystemExit(
            f"benchmark: no expert bag {bag} with mapping {mapping} (bags/experts/README.md)"
        )
    try:
        seeds = [int(seed) for seed in args.seeds.split(",")]
    except ValueError:
        raise SystemExit(
            f"benchmark: --seeds {args.seeds!r} is not a list of integers"
        ) from None
    algos = [algo.strip() for algo in args.algos.split(",") if algo.strip()]
    for algo in algos:
        algo_parameters(algo, args.beta)
    if args.jobs < 1 or not 0 <= args.first_domain <= 232:
        raise SystemExit(
            f"benchmark: --jobs {args.jobs} from --first-domain {args.first_domain}: "
            "at least one job, DDS domains 0..232"
        )
    settings = Settings(
        task=args.task,
        steps=args.steps,
        beta=args.beta,
        batch_size=args.batch_size,
        eval_interval=args.eval_interval,
        eval_episodes=args.eval_episodes,
        threads=args.threads,
        learner=args.learner or build_learner(),
        first_domain=args.first_domain,
        stall_s=args.stall_seconds,
        extra_parameters=tuple(parse_parameter(text) for text in args.param),
        runs=args.runs,
        results=args.results,
        expert_bag=bag,
        expert_mapping=mapping,
    )
    benchmark = Benchmark(settings)
    signal.signal(signal.SIGINT, benchmark.stop)
    signal.signal(signal.SIGTERM, benchmark.stop)
    # Seeds outermost: a stopped benchmark has whole seeds of every algo rather than one algo.
    runs = [Run(algo, seed) for seed in seeds for algo in algos]
    paper_beta = f", sac_eo_paper's beta {args.beta}" if "sac_eo_paper" in algos else ""
    extra = f", parameters {' '.join(args.param)}" if args.param else ""
    print(
        f"benchmark {args.task}: {len(runs)} runs x {args.steps} steps, expert return "
        f"{benchmark.expert:.1f}{paper_beta}, batch {args.batch_size}{extra}, "
        f"{args.jobs} at once",
        flush=True,
    )
    benchmark.run_all(runs, args.jobs)
    if benchmark.failures:
        print(
            "\n".join(["benchmark: failed runs:", *benchmark.failures]), file=sys.stderr
        )
        return 1
    if benchmark.stopping.is_set():
        return 130
    report = REPO_ROOT / "tests" / "bench" / "report.py"
    if not args.no_report and report.is_file():
        subprocess.run(
            [sys.executable, str(report), "--results", str(args.results), args.task],
            check=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
