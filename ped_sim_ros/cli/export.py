"""``ped-sim export RUN.mcap OUT [--format jupedsim-sqlite|csv] [--scenario S]``: the
trajectories of an MCAP recording as JuPedSim's SQLite trajectory file (PedPy and
JuPedSim read it) or CSV (``trajectories.commands.export_recording``; formats and
periodic corridors: docs/trajectories.md)."""
from __future__ import annotations

import json
import sys

from ped_sim_ros.trajectories.commands import (export_recording, summary_line,
                                               warnings_to_stderr)
from ped_sim_ros.trajectories.table import ExportError, TrajectoryError
from ped_sim_ros.trajectories.writers import FORMATS


def add_arguments(p) -> None:
    p.add_argument("file", help="MCAP recording (ped-sim run --record, recorder_node)")
    p.add_argument("out", help="output file (.sqlite, .db or .csv)")
    p.add_argument("--format", choices=FORMATS, default=None,
                   help="default: from the output's suffix")
    p.add_argument("--scenario", default=None,
                   help="scenario YAML of the run: its walls and obstacles give the "
                        "walkable area, a periodic world is unwrapped (without it: the "
                        "extent of the recorded map)")
    p.add_argument("--every", type=int, default=1, help="keep every k-th frame (1..100000)")
    p.add_argument("--start", type=float, default=None, help="first sim second kept")
    p.add_argument("--end", type=float, default=None, help="last sim second kept")
    p.add_argument("--wrapped", action="store_true",
                   help="periodic corridors: write positions as simulated (wrapped) "
                        "instead of continuous tracks")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def main(args) -> int:
    try:
        with warnings_to_stderr():
            res = export_recording(args.file, args.out, args.format, args.scenario,
                                   every=args.every, start=args.start, end=args.end,
                                   wrapped=args.wrapped, overwrite=args.overwrite)
    except (TrajectoryError, ExportError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(res, indent=2) if args.json else summary_line(res))
    return 0
