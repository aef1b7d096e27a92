"""``ped-sim check SCENARIO``: validate a scenario file and print what it contains."""
from __future__ import annotations

import sys

from ped_sim_ros.cli.scenario_arg import load_scenario_arg
from ped_sim_ros.scenario import summary


def add_arguments(p) -> None:
    p.add_argument("scenario")


def main(args) -> int:
    scenario, err = load_scenario_arg(args.scenario)
    if err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(summary(scenario))
    return 0
