"""The DDS options every subcommand takes (``--domain-id``, ``--interface``, ``--peer``,
``--multicast``, ``--transport``) and the ``DdsSettings`` they give. Here, not in ``cli``, so
that ``cli`` and ``bench`` both use them without importing each other."""

import argparse

from .transport import BACKENDS, DdsSettings, default_domain_id


def add_dds_arguments(
    parser: argparse.ArgumentParser, default_domain: int | None = None, several_transports: bool = False
) -> None:
    group = parser.add_argument_group("DDS")
    group.add_argument(
        "--domain-id",
        type=int,
        default=default_domain_id() if default_domain is None else default_domain,
        help="DDS domain id (default: ROS_DOMAIN_ID, else 0%s)"
        % ("" if default_domain is None else f"; this subcommand: {default_domain}"),
    )
    group.add_argument(
        "--interface",
        default="127.0.0.1",
        help="address of the only network interface DDS uses (default 127.0.0.1: this host only)",
    )
    group.add_argument(
        "--peer",
        action="append",
        dest="peers",
        help="unicast discovery peer address, repeatable (default: the interface if it is loopback)",
    )
    group.add_argument("--multicast", action="store_true", help="allow multicast discovery and data")
    group.add_argument(
        "--transport",
        choices=BACKENDS,
        default=["auto"] if several_transports else "auto",
        nargs="+" if several_transports else None,
        help="DDS stack: rclpy when it and sac_eo_msgs import (auto), else cyclonedds"
        + ("; several are measured one after the other" if several_transports else ""),
    )


def dds_settings(args: argparse.Namespace) -> DdsSettings:
    return DdsSettings(
        domain_id=args.domain_id,
        interface=args.interface,
        peers=tuple(args.peers) if args.peers else None,
        multicast=args.multicast,
    )
