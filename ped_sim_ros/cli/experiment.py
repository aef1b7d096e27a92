"""``ped-sim experiment NAME [--seeds N] [--out DIR] [--json] [--scheduler ADDR]
[--update-page]``: the validation experiments (``studies.registry``); NAME = all writes
every figure into DIR, DIR/results.json and the page DIR.md (``--out docs/results`` ->
docs/results.md); one experiment with ``--update-page`` replaces its section in them
(the other sections kept as DIR/results.json holds them). The fundamental diagram, the
bottleneck and the parameter study measure with PedPy (the extra ``analysis``)."""
from __future__ import annotations

import json
import os
import sys

from ped_sim_ros.cli.scheduler_arg import add_scheduler_argument, open_executor
from ped_sim_ros.studies.page import section_md, write_page
from ped_sim_ros.studies.registry import EXPERIMENTS, NEEDS_PEDPY, ORDER, run_experiment
from ped_sim_ros.studies.results import jsonable, merge_results, stamp, write_results
from ped_sim_ros.trajectories.pedpy_metrics import pedpy_missing


def add_arguments(p) -> None:
    p.add_argument("name", help=", ".join(ORDER) + ", all (PED_SIM_JOBS = worker "
                                "processes)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--seeds", type=int, default=None)
    p.add_argument("--out", default="out/experiments")
    p.add_argument("--update-page", action="store_true",
                   help="one experiment: replace its section in DIR/results.json and "
                        "rewrite the page DIR.md from it (all: always written)")
    add_scheduler_argument(p)


def main(args) -> int:
    name, out, seeds = args.name, args.out or "out/experiments", args.seeds
    prog = f"ped-sim experiment {name}"
    if seeds is not None and seeds < 1:
        print(f"{prog}: --seeds: expected >= 1, got {seeds}", file=sys.stderr)
        return 2
    if name != "all" and name not in EXPERIMENTS:
        print(f"ped-sim experiment: expected one of {', '.join(ORDER)} or all, got "
              f"{name!r}", file=sys.stderr)
        return 2
    names = ORDER if name == "all" else (name,)
    need = [n for n in names if n in NEEDS_PEDPY]
    why = pedpy_missing() if need else None
    if why:
        print(f"{prog}: {why}" + (f" (for {', '.join(need)})" if name == "all" else ""),
              file=sys.stderr)
        return 2
    update = args.update_page and name != "all"
    if update and not os.path.isfile(os.path.join(out, "results.json")):
        print(f"{prog}: --update-page: {os.path.join(out, 'results.json')} does not exist "
              f"(ped-sim experiment all --out {out} writes it)", file=sys.stderr)
        return 2
    executor = open_executor(args.scheduler, "ped-sim experiment")
    if executor is None:
        return 2
    command = f"ped-sim experiment {name} --out {os.path.normpath(out)}" + \
        (" --update-page" if update else "") + (f" --seeds {seeds}" if seeds else "")
    results = {}
    with executor:
        for n in names:
            results[n] = run_experiment(n, seeds, out, executor)
            results[n]["generated"] = stamp(command)
            if not args.json:
                print(section_md(results[n], out))
                sys.stdout.flush()
    if name == "all" or update:
        if update:
            page = write_page(merge_results(out, results), out)
        else:
            write_results(results, out)
            page = write_page(results, out)
        if not args.json:
            print(f"results page: {page}")
    if args.json:
        print(json.dumps(jsonable(results if name == "all" else results[name]), indent=1))
    return 0
