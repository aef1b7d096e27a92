"""``ped-sim check SCENARIO``: validate a scenario file and print what it contains."""
from __future__ import annotations

import sys

from ped_sim_ros.cli.scenario_arg import load_scenario_arg
from ped_sim_ros.scenario import summary
from ped_sim_ros.scenario.guard import MEMORY_HELP, check_cli


def add_arguments(p) -> None:
    p.add_argument("scenario")
    p.add_argument("--memory-budget", default=None, metavar="SIZE", help=MEMORY_HELP)


def main(args) -> int:
    scenario, err = load_scenario_arg(args.scenario)
    if not err:
        err = check_cli(scenario, args)[1]  # memory (limits)
    if err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(summary(scenario))
    return 0
