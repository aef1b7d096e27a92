"""``ped-sim bench``: the benchmark sections (ped_sim_ros/bench/)."""
from __future__ import annotations

from ped_sim_ros.bench.report import SECTIONS, collect, print_json, print_tables


def add_arguments(p) -> None:
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--quick", action="store_true", help="small sizes only (smoke run)")
    p.add_argument("--only", default=None,
                   help="comma list of sections: " + ",".join(SECTIONS))


def main(args) -> int:
    only = set((args.only or ",".join(SECTIONS)).split(","))
    out = collect(only, bool(args.quick))
    if args.json:
        print_json(out)
    else:
        print_tables(out)
    return 0
