"""``ped-sim sweep-d``: non-directed trails, a sweep of the diffusion constant D; table
per D, D_crit measured vs theory, plot, optional JSON (``studies.nondirected``)."""
from __future__ import annotations

import json
import sys

from ped_sim_ros.cli.scheduler_arg import add_scheduler_argument, open_executor
from ped_sim_ros.studies.nondirected import (format_sweep, lattice_params_from_scenario,
                                             plot_sweep, sweep_D)


def add_arguments(p) -> None:
    p.add_argument("--scenario", default=None, help="lattice scenario (default nondirected)")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--plot", default="out/sweep_d.png")
    p.add_argument("--d-values", type=float, nargs="+", default=None,
                   help="diffusion constants to sweep (default: around the theory's D_crit)")
    p.add_argument("--json", action="store_true")
    add_scheduler_argument(p)


def main(args) -> int:
    try:
        params = lattice_params_from_scenario(args.scenario)
    except (ValueError, FileNotFoundError) as exc:
        print(f"ped-sim sweep-d: {exc}", file=sys.stderr)
        return 2
    # callers such as the tests may pass a namespace without the optional flags
    d_values = getattr(args, "d_values", None)
    executor = open_executor(getattr(args, "scheduler", None), "ped-sim sweep-d")
    if executor is None:
        return 2
    with executor:
        res = sweep_D(params, d_values, args.seeds or 3, executor)
    if args.plot:
        res["plot"] = plot_sweep(res, args.plot)
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        print(format_sweep(res))
        if args.plot:
            print(f"plot: {res['plot']}")
    return 0
