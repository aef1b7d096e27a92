"""``ped-sim experiment NAME [--seeds N] [--out DIR] [--json] [--scheduler ADDR]``: the
validation experiments (``studies.registry``); NAME = all writes every figure into DIR,
DIR/results.json and the page DIR.md (``--out docs/results`` -> docs/results.md)."""
from __future__ import annotations

import json
import sys

from ped_sim_ros.cli.scheduler_arg import add_scheduler_argument, open_executor
from ped_sim_ros.studies.page import section_md, write_page
from ped_sim_ros.studies.registry import EXPERIMENTS, ORDER, run_experiment
from ped_sim_ros.studies.results import jsonable, write_results


def add_arguments(p) -> None:
    p.add_argument("name", help=", ".join(ORDER) + ", all (PED_SIM_JOBS = worker "
                                "processes)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--seeds", type=int, default=None)
    p.add_argument("--out", default="out/experiments")
    add_scheduler_argument(p)


def main(args) -> int:
    name, out, seeds = args.name, args.out or "out/experiments", args.seeds
    if seeds is not None and seeds < 1:
        print(f"ped-sim experiment: --seeds: expected >= 1, got {seeds}", file=sys.stderr)
        return 2
    if name != "all" and name not in EXPERIMENTS:
        print(f"ped-sim experiment: expected one of {', '.join(ORDER)} or all, got "
              f"{name!r}", file=sys.stderr)
        return 2
    executor = open_executor(args.scheduler, "ped-sim experiment")
    if executor is None:
        return 2
    results = {}
    with executor:
        for n in ORDER if name == "all" else (name,):
            results[n] = run_experiment(n, seeds, out, executor)
            if not args.json:
                print(section_md(results[n], out))
                sys.stdout.flush()
    if name == "all":
        write_results(results, out)
        page = write_page(results, out)
        if not args.json:
            print(f"results page: {page}")
    if args.json:
        print(json.dumps(jsonable(results if name == "all" else results[name]), indent=1))
    return 0
