"""Command line: ``python -m sim_bridge [run] --task walker-stand --num-envs 4 --seed 0 ...``.

Subcommands: ``run`` (the default: the bridge node), ``bench`` (throughput over DDS against raw
stepping), ``record`` (expert rollouts into a rosbag2 MCAP bag), ``responder`` (a trivial learner,
for benchmarks and tests). ``bridge`` is the console entry point (``ros2 run sac_eo_sim_bridge
bridge``).
"""

import argparse
import json
import logging
import signal
import sys

from cyclonedds.core import DDSException

from .dds_options import add_dds_arguments, dds_settings
from .envs import TASKS
from .transport import open_transport

SUBCOMMANDS = ("run", "bench", "record", "responder")


def add_bridge_arguments(parser: argparse.ArgumentParser) -> None:
    from .bridge import FALLBACKS

    parser.add_argument("--task", required=True, choices=TASKS, help="dm_control task, domain-task")
    parser.add_argument("--num-envs", type=int, default=1, help="environments in this process")
    parser.add_argument("--seed", type=int, default=0, help="base seed; env i uses seed + env id")
    parser.add_argument(
        "--first-env-id",
        type=int,
        default=0,
        help="this bridge owns env ids first..first+num_envs-1 (disjoint ranges across hosts)",
    )
    parser.add_argument(
        "--action-timeout",
        type=float,
        default=5.0,
        help="seconds to wait for an action while a learner is present (default 5)",
    )
    parser.add_argument(
        "--fallback",
        choices=FALLBACKS,
        default="hold",
        help="on timeout: hold the last action, apply zero, or keep waiting (default hold)",
    )
    parser.add_argument(
        "--echo",
        action="store_true",
        help="print every published message and every received action as a JSON line on stdout",
    )
    parser.add_argument(
        "--stop-grace",
        type=float,
        default=0.5,
        help="on SIGINT/SIGTERM, seconds to wait for the last actions (stepped as truncated)",
    )


class StopSignals:
    """SIGINT/SIGTERM ask for a clean stop; a second signal stops at once."""

    def __init__(self):
        self.requested = False
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __call__(self) -> bool:
        return self.requested


def run_bridge(args: argparse.Namespace) -> int:
    from .bridge import Bridge, BridgeConfig

    config = BridgeConfig(
        task=args.task,
        num_envs=args.num_envs,
        seed=args.seed,
        first_env_id=args.first_env_id,
        action_timeout_s=args.action_timeout,
        fallback=args.fallback,
        stop_grace_s=args.stop_grace,
    )
    stop = StopSignals()
    with open_transport(args.transport, dds_settings(args)) as transport:
        from .responder import echo_json_line

        bridge = Bridge(config, transport, echo=echo_json_line if args.echo else None)
        logging.getLogger("sim_bridge").info(
            "bridge %s: %s x%d (env ids %d..%d) on %s domain %d",
            config.bridge_id,
            config.task,
            config.num_envs,
            config.first_env_id,
            config.first_env_id + config.num_envs - 1,
            transport.name,
            args.domain_id,
        )
        counters = bridge.run(should_stop=stop)
    # The last stdout line is a machine-readable summary.
    print(json.dumps({"bridge_id": config.bridge_id, **counters.as_dict()}), flush=True)
    return 0


def run_responder(args: argparse.Namespace) -> int:
    from .responder import Responder, echo_json_line

    stop = StopSignals()
    with open_transport(args.transport, dds_settings(args), node_name="sac_eo_responder") as transport:
        responder = Responder(transport, echo=echo_json_line if args.echo else None)
        while not stop() and (args.transitions is None or responder.transitions < args.transitions):
            responder.spin_once()
        transport.flush(timeout_s=1.0)
    return 0


def build_parser(command: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=f"python -m sim_bridge {command}",
        description=__doc__ if command == "run" else None,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    if command == "run":
        add_bridge_arguments(parser)
        add_dds_arguments(parser)
    elif command == "responder":
        parser.add_argument("--transitions", type=int, help="exit after this many transitions")
        parser.add_argument("--echo", action="store_true", help="print each message as a JSON line")
        add_dds_arguments(parser)
    elif command == "bench":
        from .bench import add_bench_arguments

        add_bench_arguments(parser)
        add_dds_arguments(parser, default_domain=BENCH_DOMAIN_ID, several_transports=True)
    elif command == "record":
        from .record import add_record_arguments

        add_record_arguments(parser)
    return parser


# The benchmark runs on its own domain so a learner or bridge running on the default one never
# answers (or disturbs) it.
BENCH_DOMAIN_ID = 19


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = argv.pop(0) if argv and argv[0] in SUBCOMMANDS else "run"
    args = build_parser(command).parse_args(argv)
    # force: dm_control's absl has put its own handler on the root logger at import, and that one
    # let nothing below WARNING through (the bridge's INFO lines never showed).
    logging.basicConfig(
        level=args.log_level,
        stream=sys.stderr,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
        force=True,
    )
    try:
        return run_command(command, args)
    except DDSException as error:
        where = f"domain {getattr(args, 'domain_id', '?')}, interface {getattr(args, 'interface', '?')}"
        print(f"sim_bridge {command}: DDS failed ({where}): {error}", file=sys.stderr)
        return 2


def run_command(command: str, args: argparse.Namespace) -> int:
    if command == "run":
        return run_bridge(args)
    if command == "responder":
        return run_responder(args)
    if command == "bench":
        from .bench import run_bench_command

        return run_bench_command(args)
    from .record import run_record_command

    return run_record_command(args)
