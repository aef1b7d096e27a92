"""The ``ped-sim`` command.

Subcommands are thin: they parse arguments and call the module that owns the work, so
that importing the CLI costs nothing (rclpy and numba load only when a command needs
them).
"""
from __future__ import annotations

import argparse
import os
import sys


def _localhost_by_default() -> None:
    """Keep DDS discovery on this machine unless the user chose otherwise.

    ``ped-sim`` is a tool people start on laptops and CI machines: by default nothing it
    starts is reachable from, or multicast onto, the network. Set
    ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET to talk to a robot on the network (README).
    """
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ped-sim", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    from ped_sim_ros import commands
    commands.register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    _localhost_by_default()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        rc = args.func(args)
    except KeyboardInterrupt:
        return 130
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
