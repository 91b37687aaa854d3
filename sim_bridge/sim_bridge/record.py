"""Expert recording: roll out a controller and store its states as a rosbag2 MCAP bag.

The bag (rosbag2 version 9, MCAP storage, CDR) holds:

- ``/expert/state`` (``sac_eo_msgs/msg/ExpertState``): every state of every episode, the reset
  state first (step 0) and the last one with ``terminal = true``; ``episode`` counts from 0.
- ``/expert/episode_return`` (``sac_eo_msgs/msg/EpisodeReturn``): one per episode, after its last
  state.
- ``custom_data`` in metadata.yaml: ``sac_eo.expert_returns`` (JSON list, one per episode),
  ``sac_eo.task``, ``sac_eo.controller``, ``sac_eo.seed``, ``sac_eo.observation_names`` (JSON).

Message times are simulated: recording start + (global step index) * control timestep, so a bag is
a faithful clock of the expert. Episodes are written only once complete: stopping (Ctrl-C,
SIGTERM) drops the running episode and closes the bag properly.
"""

import argparse
import json
import signal
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from . import cdr, msgs
from .checkpoint_policy import CheckpointError
from .envs import TASKS, Env
from .experts import DEFAULT_CONTROLLERS, UnknownControllerError, make_controller, rollout

TOPIC_EXPERT_STATE = "/expert/state"
TOPIC_EPISODE_RETURN = "/expert/episode_return"


@dataclass(frozen=True)
class RecordedEpisode:
    states: list[np.ndarray]
    episode_return: float
    terminal: bool


def record_expert(
    task: str,
    controller_name: str,
    episodes: int,
    seed: int,
    output: Path,
    should_stop=lambda: False,
) -> list[RecordedEpisode]:
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    env = Env(task, seed)
    controller = make_controller(controller_name, env)
    dt_ns = round(env.spec.control_timestep * 1e9)
    start_ns = time.time_ns()
    typestore = msgs.rosbags_typestore()
    recorded: list[RecordedEpisode] = []
    with Writer(output, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        state_conn = writer.add_connection(
            TOPIC_EXPERT_STATE, msgs.ROS_TYPE_NAMES[msgs.ExpertState], typestore=typestore
        )
        return_conn = writer.add_connection(
            TOPIC_EPISODE_RETURN, msgs.ROS_TYPE_NAMES[msgs.EpisodeReturn], typestore=typestore
        )
        global_step = 0
        for episode in range(episodes):
            if should_stop():
                break
            states, episode_return, terminal = rollout(env, controller, should_stop)
            if states is None:
                break
            for step, state in enumerate(states):
                stamp = start_ns + (global_step + step) * dt_ns
                message = msgs.ExpertState(
                    header=msgs.header_at(stamp),
                    episode=episode,
                    step=step,
                    state=state,
                    terminal=step == len(states) - 1,
                )
                writer.write(state_conn, stamp, cdr.encode(message))
            global_step += len(states)
            last_stamp = start_ns + (global_step - 1) * dt_ns
            summary = msgs.EpisodeReturn(
                header=msgs.header_at(last_stamp),
                episode=episode,
                length=len(states) - 1,
                episode_return=episode_return,
            )
            writer.write(return_conn, last_stamp, cdr.encode(summary))
            recorded.append(RecordedEpisode(states, episode_return, terminal))
        writer.set_custom_data("sac_eo.task", task)
        writer.set_custom_data("sac_eo.controller", controller_name)
        writer.set_custom_data("sac_eo.seed", str(seed))
        writer.set_custom_data("sac_eo.observation_names", json.dumps(list(env.spec.observation_names)))
        writer.set_custom_data("sac_eo.expert_returns", json.dumps([e.episode_return for e in recorded]))
    return recorded


def add_record_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", required=True, choices=TASKS)
    parser.add_argument(
        "--controller",
        help="pd, lqr, swingup, energy, checkpoint:<run_dir>/checkpoint for a learner's policy "
        "(deterministic), or module:function for another trained policy "
        f"(default per task: {', '.join(f'{t}={c}' for t, c in DEFAULT_CONTROLLERS.items())})",
    )
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output", type=Path, required=True, help="bag folder to create (must not exist)")
    parser.add_argument("--json", action="store_true", help="end with one JSON line of the returns")


def run_record_command(args: argparse.Namespace) -> int:
    controller = args.controller or DEFAULT_CONTROLLERS.get(args.task)
    if controller is None:
        raise SystemExit(f"record: no default controller for {args.task}; pass --controller module:function")
    if args.output.exists():
        raise SystemExit(f"record: {args.output} exists already; not overwriting")
    stop = {"requested": False}

    def request_stop(signum, frame):
        stop["requested"] = True

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, request_stop)
    try:
        episodes = record_expert(
            args.task, controller, args.episodes, args.seed, args.output, lambda: stop["requested"]
        )
    except (UnknownControllerError, CheckpointError) as error:
        raise SystemExit(f"record: {error}") from error
    returns = [e.episode_return for e in episodes]
    print(f"{args.output}: {len(episodes)} episodes of {args.task} by {controller}, returns {returns}")
    if args.json:
        print(json.dumps({"bag": str(args.output), "episodes": len(episodes), "expert_returns": returns}))
    return 0
