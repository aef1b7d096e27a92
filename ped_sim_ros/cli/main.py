"""The ``ped-sim`` command.

Subcommands are thin: they parse arguments and call the module that owns the work. Only
the chosen subcommand's module is imported (``COMMANDS``), so that ``ped-sim check``
does not pay for what ``run`` or ``bench`` load (numba kernels, matplotlib; rclpy
takes seconds).
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

#: subcommand -> (module in ped_sim_ros/cli/, one-line help), in the order of --help
COMMANDS = {
    "run": ("run", "run a scenario (sim + scenario nodes), record, draw"),
    "check": ("check", "validate a scenario file and print what it contains"),
    "bench": ("bench", "benchmarks: step time, publish path, trails, recording, sensors"),
    "info": ("info", "summarise an MCAP recording, like `ros2 bag info`"),
    "replay": ("replay", "republish an MCAP recording with its timing and /clock"),
    "evaluate": ("evaluate", "a robot's social-navigation metrics from a recording"),
    "export": ("export", "trajectories of an MCAP recording as JuPedSim SQLite (PedPy "
                         "reads it) or CSV"),
    "sweep-d": ("sweep_d", "non-directed trails: sweep the diffusion constant D"),
    "experiment": ("experiment", "validation experiments (docs/results.md)"),
}


def _localhost_by_default() -> None:
    """Keep DDS discovery on this machine unless the user chose otherwise.

    ``ped-sim`` is a tool people start on laptops and CI machines: by default nothing it
    starts is reachable from, or multicast onto, the network. Set
    ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET to talk to a robot on the network (README).
    """
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; the arguments of ``command`` only (None: of every subcommand)."""
    p = argparse.ArgumentParser(prog="ped-sim", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    for name, (module, help_) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_)
        if command is None or command == name:
            mod = importlib.import_module(f"ped_sim_ros.cli.{module}")
            mod.add_arguments(sp)
            sp.set_defaults(func=mod.main)
    return p


def main(argv: list[str] | None = None) -> int:
    _localhost_by_default()
    probe = argparse.ArgumentParser(add_help=False)
    probe.add_argument("command", nargs="?")
    known, _ = probe.parse_known_args(argv)
    parser = build_parser(known.command if known.command in COMMANDS else "")
    args = parser.parse_args(argv)
    try:
        rc = int(args.func(args) or 0)
    except KeyboardInterrupt:
        rc = 130
    except (MemoryError, ValueError, RecursionError) as e:  # one line, never a traceback
        if os.environ.get("PED_SIM_TRACEBACK"):
            raise
        from ped_sim_ros.scenario.guard import one_line
        print(f"error: {one_line(e, args)}", file=sys.stderr)
        rc = 2
    if argv is None and "ped_sim_ros.ros.context" in sys.modules:
        # a ROS command (run, replay) was this process's job, and its nodes are shut
        # down: end without the interpreter's teardown (ros/context.py, "Exit")
        sys.modules["ped_sim_ros.ros.context"].exit_now(rc)
    return rc
