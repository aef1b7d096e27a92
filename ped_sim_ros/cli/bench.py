"""``ped-sim bench``: the benchmark sections (ped_sim_ros/bench/)."""
from __future__ import annotations

import json
import sys

from ped_sim_ros.bench.report import SECTIONS, collect, print_json, print_tables


def add_arguments(p) -> None:
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--quick", action="store_true", help="small sizes only (smoke run)")
    p.add_argument("--only", default=None,
                   help="comma list of sections: " + ",".join(SECTIONS))
    p.add_argument("--plot", nargs="?", const="docs/bench_scaling.png", default=None,
                   metavar="PNG", help="draw ms/step against N, ours and the peers, "
                   "log-log (default file docs/bench_scaling.png; measures core,peers "
                   "unless --only or --from says otherwise)")
    p.add_argument("--from", dest="from_json", default=None, metavar="JSON",
                   help="report (and --plot) the output of an earlier --json run "
                        "instead of measuring")


def main(args) -> int:
    if args.from_json:
        try:
            with open(args.from_json) as f:
                out = json.load(f)
        except (OSError, ValueError) as e:
            raise SystemExit(f"--from {args.from_json}: cannot read a bench JSON file: "
                             f"{e}") from None
    else:
        default = "core,peers" if args.plot else ",".join(SECTIONS)
        only = set((args.only or default).split(","))
        unknown = only - set(SECTIONS)
        if unknown:
            raise SystemExit(f"--only: unknown section(s) {', '.join(sorted(unknown))}; "
                             f"expected some of {','.join(SECTIONS)}")
        out = collect(only, bool(args.quick))
    if args.json:
        print_json(out)
    else:
        print_tables(out)
    if args.plot:
        from ped_sim_ros.bench.plot import plot_scaling
        print(f"wrote {plot_scaling(out, args.plot)}", file=sys.stderr)
    return 0
