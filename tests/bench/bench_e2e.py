"""End-to-end throughput: env-steps/s of bridge + learner over DDS with updates on, against the
bound from the parts measured in the same run, 1 / (in-process time per env step + raw
dm_control step time), for N envs; Stable-Baselines3 SAC (PyTorch CPU) on the same task and
batch as the peer.

Run through `scripts/bench-e2e` (it builds the release binaries first). Domain id 35.

- Where a long run is: per task and mode the learner first collects `--model-buffer` (1e5, the
  paper's D^m) env steps into D and D^m with no updates and no expert data, from a bridge of
  `--prefill-envs` envs, and checkpoints them; every measured case resumes a copy of that run
  with learning_starts lowered (and, for SAC-EO, the expert bag), so SAC-EO's models train over
  a full D^m at every trajectory start.
- in-process time per env step, per mode and N: `bench_update --ours-only --mode sac|sac_eo`
  (release, 256-256, the task's observation and action sizes, the given batch and threads).
  For SAC-EO: its update (expert term, second actor), the action of one observation, and a
  trajectory start (model epochs over the full D^m, the trust pass over D^e) over the
  trajectory's env steps (N episodes: see `trajectory_steps`).
- raw step time: the bridge's own envs stepped in this process (sim_bridge.bench.RawStepper).
- end to end: the release learner (hidden 256, the given batch, one update per env step) and
  `python -m sim_bridge` with N envs, on each of `--transports`: cyclonedds (this venv, the
  embedded default) and rclpy (`--ros-python`, Fast DDS; scripts/setup-ros-venv makes it);
  env-steps/s from the learner's /learner/status (received here with cyclonedds) over
  `--window-trajectories` Algorithm 1 trajectories (3), after the first one's start.
- a profile of one SAC-EO trajectory per case: bench_update's phases times their counts, the
  raw env steps, and the rest of the measured wall time (DDS, both loops, waiting).
- SB3: SAC("MlpPolicy", net_arch [256, 256], the same batch, train_freq 1, gradient_steps 1),
  torch with the given threads, on the same env class, in this process, over `--seconds`;
  skipped with a message when torch or stable_baselines3 is not installed.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from e2e_support import (
    REPO_ROOT,
    ROS_VENV_PYTHON,
    Child,
    StatusListener,
    bridge_command,
    child_env,
    learner_command,
)
from sim_bridge.bench import RawStepper
from sim_bridge.envs import Env

DOMAIN_ID = 35
MODES = {"sac": "plain SAC", "sac_eo": "SAC-EO"}
TRANSPORTS = ("cyclonedds", "rclpy")
# The key of a measured rate: what the ratio tables compare along one of its parts.
RATE_KEY = ("task", "mode", "transport", "N")


def bench_update_phases(
    bench_update: Path, mode: str, task: str, num_envs: int, args
) -> dict:
    """Per env step, of `mode`'s updates (and SAC-EO's trajectory start and acting) at `task`'s
    sizes: bench_update's JSON for the batch (`ours_ms` the sum, SAC-EO's phases beside it)."""
    spec = Env(task, 0).spec
    command = [
        bench_update,
        *("--ours-only", "--mode", mode, "--batches", str(args.batch)),
        *("--obs-dim", str(spec.observation_size), "--act-dim", str(spec.action_size)),
        *("--threads", str(args.threads), "--iters", "60", "--rounds", "1"),
        *("--warmup", "10"),
    ]
    if mode == "sac_eo":
        command += [
            *("--model-buffer", str(args.model_buffer)),
            *("--episode-length", str(trajectory_steps(task, num_envs))),
            *("--trajectory-starts", "1"),
        ]
    result = subprocess.run(command, capture_output=True, text=True, check=True)
    return json.loads(result.stdout.strip().splitlines()[-1])[f"batch_{args.batch}"]


def trajectory_steps(task: str, num_envs: int) -> int:
    """Env steps learned per Algorithm 1 trajectory: one starts at an episode's first step once
    E (the episode length) steps were learned since the last, and N envs' episodes run side by
    side, so with N envs a trajectory spans N episodes."""
    return num_envs * Env(task, 0).spec.episode_length


def raw_step_ms(task: str, num_envs: int, seconds: float) -> float:
    stepper = RawStepper(task, num_envs, seed=0)
    steps = stepper.run(seconds)
    return 1e3 * seconds / steps


def zero_policy(spec):
    """The recorder's policy hook: a stand-in expert for tasks without a shipped bag (speed only)."""
    action = (spec.action_low + spec.action_high) / 2
    return lambda observation: action


def expert_source(task: str, work: Path) -> tuple[Path, Path]:
    """(bag, mapping) of expert states for the task: the shipped bag, else 2 recorded episodes."""
    shipped = REPO_ROOT / "bags" / "experts" / task
    if shipped.is_dir():
        return shipped, REPO_ROOT / "bags" / "experts" / f"{task}.map.toml"
    bag = work / f"expert-{task}"
    subprocess.run(
        [
            sys.executable,
            *("-m", "sim_bridge", "record", "--task", task, "--episodes", "2"),
            *("--controller", "bench_e2e:zero_policy", "--output", str(bag)),
        ],
        check=True,
        capture_output=True,
        env={
            **child_env(),
            "PYTHONPATH": f"{Path(__file__).parent}:{child_env()['PYTHONPATH']}",
        },
    )
    size = len(Env(task, 0).spec.observation_names)
    mapping = work / f"expert-{task}.map.toml"
    mapping.write_text(
        '[episodes]\nfield = { topic = "/expert/state", field = "episode" }\n\n'
        f'[[state]]\ntopic = "/expert/state"\nfields = ["state[0:{size}]"]\n'
    )
    return bag, mapping


def transport_bridge_command(transport: str, task: str, num_envs: int, args) -> list:
    """The bridge as a user starts it on `transport`: rclpy runs in the ROS Python."""
    command = bridge_command(task, DOMAIN_ID, num_envs, 0, "--transport", transport)
    if transport == "rclpy":
        command[0] = args.ros_python
    return command


def learner_params(mode: str, args) -> dict:
    return {
        "status_rate_hz": 4.0,
        "eval_interval_steps": 0,
        "checkpoint_with_replay": "false",
        "sac.hidden": 256,
        "sac.batch_size": args.batch,
        "sac.learning_starts": args.learning_starts,
        "sac.threads": args.threads,
        "sac.expert_weighting": "sac" if mode == "sac" else "adaptive",
    }


def prefilled_run(learner: Path, task: str, mode: str, args, work: Path) -> Path:
    """A run directory whose checkpoint holds `--model-buffer` env steps in D and D^m, so that
    the measured window starts where a long run is (the paper's D^m of 1e5 full). The learner
    collects them itself from a bridge of `--prefill-envs` envs with no updates (learning_starts
    above them) and no expert data (so no model training); each case resumes a copy, with
    learning_starts lowered and the expert bag added."""
    run_dir = work / f"prefill-{task}-{mode}"
    params = {
        **learner_params(mode, args),
        "sac.learning_starts": args.model_buffer + 1,
        "max_env_steps": args.model_buffer,
        "checkpoint_with_replay": "true",
    }
    learner_child = Child(
        f"prefill-learner-{task}-{mode}",
        learner_command(learner, run_dir, DOMAIN_ID, params),
        work,
    )
    bridge = Child(
        f"prefill-bridge-{task}-{mode}",
        bridge_command(task, DOMAIN_ID, args.prefill_envs, 0),
        work,
    )
    try:
        code = learner_child.process.wait(
            timeout=args.start_timeout_s + args.model_buffer / 50
        )
        assert code == 0 and (run_dir / "checkpoint").is_dir(), (
            f"prefill learner exited {code}:\n{learner_child.text()[-3000:]}"
        )
    finally:
        learner_child.stop()
        bridge.stop()
    return run_dir


def end_to_end(
    learner: Path,
    task: str,
    mode: str,
    transport: str,
    num_envs: int,
    args,
    work: Path,
    expert: tuple[Path, Path],
    prefilled: Path,
) -> tuple[float, str]:
    """env-steps/s over `--window-trajectories` trajectories, and a note (eps_k, updates/step)."""
    run_dir = work / f"run-{task}-{mode}-{transport}-{num_envs}"
    shutil.copytree(prefilled, run_dir)
    params = {**learner_params(mode, args), "max_env_steps": 0}
    if mode == "sac_eo":
        params["expert_bag"], params["expert_mapping"] = expert
    status = StatusListener(DOMAIN_ID)
    children = [
        Child(
            f"learner-{mode}-{num_envs}",
            learner_command(learner, run_dir, DOMAIN_ID, params, resume=True),
            work,
        ),
        Child(
            f"bridge-{mode}-{transport}-{num_envs}",
            transport_bridge_command(transport, task, num_envs, args),
            work,
        ),
    ]
    try:
        resumed = status.wait_until(
            lambda s: True, args.start_timeout_s, "the resumed learner", tuple(children)
        )
        # The first trajectory starts (and its models train) at the first episode; the window
        # begins after it, so it holds `--window-trajectories` later trajectory starts.
        start = status.wait_until(
            lambda s: (
                s.phase == "training"
                and s.env_steps >= resumed.env_steps + args.warmup_steps
            ),
            args.start_timeout_s,
            "training",
            tuple(children),
        )
        window = args.window_trajectories * trajectory_steps(task, num_envs)
        end = status.wait_until(
            lambda s: s.env_steps - start.env_steps >= window,
            args.start_timeout_s + window / args.slowest_rate,
            "the window",
            tuple(children),
        )
        rate = (end.env_steps - start.env_steps) / (stamp(end) - stamp(start))
        updates_per_step = (end.updates - start.updates) / max(
            1, end.env_steps - start.env_steps
        )
        return rate, f"eps_k {end.eps_k:.3f}, {updates_per_step:.2f} updates/step"
    finally:
        for child in children:
            child.stop()
        status.close()


def stamp(status) -> float:
    return status.header.stamp.sec + 1e-9 * status.header.stamp.nanosec


def sb3_rate(task: str, args) -> tuple[float | None, str]:
    try:
        import gymnasium as gym
        import numpy as np
        import torch
        from stable_baselines3 import SAC
        from stable_baselines3.common.callbacks import BaseCallback
    except ImportError as error:
        return None, f"skipped: {error} (pip install -r requirements/bench.txt)"
    torch.set_num_threads(args.threads)

    class BridgeEnv(gym.Env):
        def __init__(self):
            self.env = Env(task, 0)
            spec = self.env.spec
            size = len(spec.observation_names)
            self.observation_space = gym.spaces.Box(
                -np.inf, np.inf, (size,), np.float32
            )
            self.action_space = gym.spaces.Box(
                spec.action_low.astype(np.float32), spec.action_high.astype(np.float32)
            )

        def reset(self, *, seed=None, options=None):
            return self.env.reset().astype(np.float32), {}

        def step(self, action):
            result = self.env.step(np.asarray(action, dtype=np.float64))
            return (
                np.asarray(result.observation, dtype=np.float32),
                result.reward,
                result.terminal,
                result.truncated,
                {},
            )

    class Window(BaseCallback):
        def __init__(self):
            super().__init__()
            self.marks: list[tuple[int, float]] = []

        def _on_step(self) -> bool:
            if self.num_timesteps == args.learning_starts + args.warmup_steps:
                self.marks.append((self.num_timesteps, time.perf_counter()))
            if self.marks and time.perf_counter() - self.marks[0][1] >= args.seconds:
                self.marks.append((self.num_timesteps, time.perf_counter()))
                return False
            return True

    model = SAC(
        "MlpPolicy",
        BridgeEnv(),
        batch_size=args.batch,
        learning_starts=args.learning_starts,
        train_freq=1,
        gradient_steps=1,
        policy_kwargs={"net_arch": [256, 256]},
        device="cpu",
        seed=0,
    )
    window = Window()
    model.learn(total_timesteps=10**9, callback=window)
    (steps0, time0), (steps1, time1) = window.marks
    return (steps1 - steps0) / (
        time1 - time0
    ), f"torch {torch.__version__}, {args.threads} threads"


def print_ratios(rates: dict, part: str, top: str, bottom: str, title: str) -> None:
    """A table of `top` / `bottom` rates: the pairs of rows that differ only in `part`."""
    position = RATE_KEY.index(part)
    names = [name for name in RATE_KEY if name != part]
    ratios = []
    for key, rate in rates.items():
        peer = (*key[:position], bottom, *key[position + 1 :])
        if key[position] == top and peer in rates:
            rest = [value for name, value in zip(RATE_KEY, key) if name != part]
            ratios.append((rest, rate / rates[peer]))
    if ratios:
        print()
        print(f"| {' | '.join(names)} | {title} |")
        print("|---" * (len(names) + 1) + "|")
        for rest, ratio in ratios:
            print(f"| {' | '.join(str(value) for value in rest)} | {ratio:.2f} |")


def print_profile(row: dict, phases: dict) -> None:
    """Where one SAC-EO trajectory's wall time goes: bench_update's phases (the same sizes, D^m
    full) times their count in a trajectory, the raw env steps, and the rest of the measured
    wall time (DDS, the two processes' loops, waiting)."""
    steps = trajectory_steps(row["task"], row["num_envs"])
    wall_s = steps / row["steps_per_s"]
    parts = {
        "model epochs over D^m": phases["model_epochs_ms"] / 1e3,
        "trust pass (delta_max, d_ref, w(s)) and D^e_b": phases["trust_ms"] / 1e3,
        f"{steps} updates": steps * phases["update_ms"] / 1e3,
        f"{steps} actions (one observation each)": steps * phases["act_ms"] / 1e3,
        f"{steps} raw env steps": steps * row["step_ms"] / 1e3,
    }
    parts["the rest: DDS, both loops, waiting"] = wall_s - sum(parts.values())
    print()
    print(
        f"One SAC-EO trajectory, {row['task']} N={row['num_envs']} over "
        f"{row['transport']}: {steps} env steps, {wall_s:.1f} s end to end"
    )
    print("| phase | s per trajectory | share |")
    print("|---|---|---|")
    for name, seconds in parts.items():
        print(f"| {name} | {seconds:.2f} | {seconds / wall_s:.0%} |")


def absolute_path(text: str) -> Path:
    """A path argument made absolute now: the children run in a scratch directory. Not
    resolved: a venv's `bin/python` is a link whose target would leave the venv."""
    return Path(text).absolute()


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--learner", type=absolute_path, required=True, help="release learner binary"
    )
    parser.add_argument(
        "--bench-update",
        type=absolute_path,
        required=True,
        help="release bench_update binary",
    )
    parser.add_argument("--task", nargs="+", default=["walker-walk", "point_mass-easy"])
    parser.add_argument("--num-envs", nargs="+", type=int, default=[1, 4])
    parser.add_argument("--modes", nargs="+", choices=list(MODES), default=list(MODES))
    parser.add_argument(
        "--transports",
        nargs="+",
        choices=TRANSPORTS,
        default=["cyclonedds"],
        help="the bridge's transports, each measured in this run",
    )
    parser.add_argument(
        "--ros-python",
        type=absolute_path,
        default=os.environ.get("SAC_EO_ROS_PYTHON", ROS_VENV_PYTHON),
        help="the Python with rclpy and sac_eo_msgs, for --transports rclpy",
    )
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument(
        "--seconds", type=float, default=20.0, help="SB3's measured window"
    )
    parser.add_argument(
        "--model-buffer",
        type=int,
        default=100_000,
        help="env steps in D and D^m when a window begins (the paper's D^m, full)",
    )
    parser.add_argument(
        "--prefill-envs", type=int, default=16, help="the envs that collect them"
    )
    parser.add_argument(
        "--window-trajectories",
        type=int,
        default=3,
        help="Algorithm 1 trajectories per measured window (each starts with model epochs)",
    )
    parser.add_argument(
        "--slowest-rate",
        type=float,
        default=5.0,
        help="env-steps/s below which a window times out",
    )
    parser.add_argument("--learning-starts", type=int, default=1000)
    parser.add_argument(
        "--warmup-steps",
        type=int,
        default=100,
        help="steps after the resume (and the first trajectory's model epochs) before the window",
    )
    parser.add_argument("--start-timeout-s", type=float, default=180.0)
    parser.add_argument("--no-sb3", action="store_true")
    parser.add_argument(
        "--json", action="store_true", help="end with one JSON line of the rows"
    )
    args = parser.parse_args()
    if "rclpy" in args.transports and not args.ros_python.is_file():
        parser.error(
            f"--transports rclpy: no ROS Python at {args.ros_python} "
            "(make it with scripts/setup-ros-venv, or pass --ros-python)"
        )

    rows, profiles = [], []
    with tempfile.TemporaryDirectory(prefix="bench-e2e-") as scratch:
        work = Path(scratch)
        for task in args.task:
            expert = expert_source(task, work) if "sac_eo" in args.modes else None
            step_ms = raw_step_ms(task, 1, 3.0)
            sb3, sb3_note = (
                (None, "skipped: --no-sb3") if args.no_sb3 else sb3_rate(task, args)
            )
            print(
                f"{task}: SB3 SAC {sb3 if sb3 is None else round(sb3, 1)} env-steps/s ({sb3_note})",
                flush=True,
            )
            for mode in args.modes:
                prefilled = prefilled_run(args.learner, task, mode, args, work)
                print(
                    f"{task}: {MODES[mode]}: D and D^m prefilled with {args.model_buffer} "
                    f"env steps ({args.prefill_envs} envs, no updates)",
                    flush=True,
                )
                for num_envs in args.num_envs:
                    phases = bench_update_phases(
                        args.bench_update, mode, task, num_envs, args
                    )
                    bound = 1e3 / (phases["ours_ms"] + step_ms)
                    print(
                        f"{task}: {MODES[mode]} N={num_envs}: {phases['ours_ms']:.2f} ms per "
                        f"env step (bench_update, batch {args.batch}), raw step "
                        f"{step_ms:.3f} ms -> bound {bound:.1f} env-steps/s",
                        flush=True,
                    )
                    for transport in args.transports:
                        rate, note = end_to_end(
                            args.learner,
                            *(task, mode, transport, num_envs),
                            *(args, work, expert, prefilled),
                        )
                        row = {
                            "task": task,
                            "mode": mode,
                            "transport": transport,
                            "num_envs": num_envs,
                            "steps_per_s": rate,
                            "bound": bound,
                            "update_ms": phases["ours_ms"],
                            "step_ms": step_ms,
                            "sb3_steps_per_s": sb3,
                            "note": note,
                        }
                        rows.append(row)
                        if mode == "sac_eo":
                            profiles.append((row, phases))
                        print(
                            f"  {MODES[mode]} {transport} N={num_envs}: {rate:.1f} "
                            f"env-steps/s, {rate / bound:.2f} of bound ({note})",
                            flush=True,
                        )
    print()
    print(
        "| task | mode | transport | N | end to end (env-steps/s) | bound | e2e / bound "
        "| SB3 SAC | e2e / SB3 |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        sb3 = row["sb3_steps_per_s"]
        rate = row["steps_per_s"]
        versus_sb3 = ("-", "-") if sb3 is None else (f"{sb3:.1f}", f"{rate / sb3:.2f}")
        print(
            f"| {row['task']} | {MODES[row['mode']]} | {row['transport']} | "
            f"{row['num_envs']} | {rate:.1f} | {row['bound']:.1f} | "
            f"{rate / row['bound']:.2f} | {versus_sb3[0]} | {versus_sb3[1]} |"
        )
    rates = {
        (row["task"], row["mode"], row["transport"], row["num_envs"]): row[
            "steps_per_s"
        ]
        for row in rows
    }
    print_ratios(rates, "mode", "sac_eo", "sac", "SAC-EO / SAC end to end")
    print_ratios(
        rates, "transport", "rclpy", "cyclonedds", "rclpy / cyclonedds end to end"
    )
    for row, phases in profiles:
        print_profile(row, phases)
    if args.json:
        print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
