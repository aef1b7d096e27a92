"""``python -m ped_sim_ros.studies.way_systems sweep|run|bench``: the way-system study
from a shell (docs/trails.md)."""
from __future__ import annotations

import argparse
import json
import os
import sys

from ped_sim_ros.bench.trail import bench_trail
from ped_sim_ros.studies.executor import Executor, ExecutorError
from ped_sim_ros.studies.way_systems.geometry import KINDS
from ped_sim_ros.studies.way_systems.run import run_trail_scenario
from ped_sim_ros.studies.way_systems.sweep import q_sweep, summarise_sweep
from ped_sim_ros.trajectories.table import ExportError
from ped_sim_ros.trajectories.writers import check_output


def _output_problem(flag: str, path, overwrite: bool, inputs=(), directory=False):
    """The rule of ``ped-sim``'s outputs (cli/outputs.py) for this study's own command:
    never over an input, an existing file (or a directory holding files) only with
    --overwrite; None when ``path`` may be written."""
    if path is None:
        return None
    if os.path.realpath(path) in {os.path.realpath(p) for p in inputs}:
        return f"{flag} {path}: that is an input of this command; refusing to write over it"
    if directory:
        if os.path.isfile(path):
            return f"{flag} {path}: is a file; expected a directory"
        if os.path.isdir(path) and os.listdir(path) and not overwrite:
            return f"{flag} {path}: exists and holds files (--overwrite to write into it)"
        return None
    try:
        check_output(path, overwrite)
    except ExportError as e:
        return f"{flag} {e}"
    return None


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ped_sim_ros.studies.way_systems",
                                description="way systems of the trail model (docs/trails.md)")
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("sweep", help="lambda against q over seeds")
    s.add_argument("--kind", choices=KINDS, default="triangle")
    s.add_argument("--q", default="0.001,0.002,0.004,0.008,0.012,0.016,0.024",
                   help="values of --key")
    s.add_argument("--key", default="q",
                   help="setting to sweep: q, or attractiveness (with --set "
                        "coupling=direction)")
    s.add_argument("--seeds", default="1,2,3")
    s.add_argument("--workers", type=int, default=2, help="local worker processes")
    s.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                   help="run on this Dask cluster (default: $DASK_SCHEDULER_ADDRESS; "
                        "none: local processes)")
    s.add_argument("--pictures", default=None, help="directory for one picture per run")
    s.add_argument("--set", action="append", default=[],
                   help="way-system setting key=value (e.g. sigma=0.3 cutoff=1.5)")
    s.add_argument("--json", default=None, help="write all rows to this file")
    s.add_argument("--overwrite", action="store_true",
                   help="replace an existing --json file / write into a --pictures "
                        "directory that holds files")
    r = sub.add_parser("run", help="one scenario file, with picture and metrics")
    r.add_argument("scenario")
    r.add_argument("--picture", default=None)
    r.add_argument("--q", type=float, default=None)
    r.add_argument("--seed", type=int, default=None)
    r.add_argument("--duration", type=float, default=None)
    r.add_argument("--overwrite", action="store_true", help="replace an existing --picture")
    b = sub.add_parser("bench", help="trail cost per step (bench_trail)")
    b.add_argument("--sizes", default="1000,10000")
    b.add_argument("--strides", default="1,4,8")
    a = p.parse_args(argv)
    if a.cmd == "sweep":
        err = (_output_problem("--json", a.json, a.overwrite)
               or _output_problem("--pictures", a.pictures, a.overwrite, directory=True))
        if err:
            print(f"{p.prog} sweep: {err}", file=sys.stderr)
            return 2
        if a.pictures:
            os.makedirs(a.pictures, exist_ok=True)
        way = {}
        for kv in a.set:
            k, _, v = kv.partition("=")
            try:
                way[k] = v if k == "coupling" else v.lower() in ("1", "true") \
                    if k == "sideways" else \
                    float(v) if k not in ("stride", "seed") else int(v)
            except ValueError:
                print(f"{p.prog} sweep: --set {kv}: expected key=number", file=sys.stderr)
                return 2
        try:
            executor = Executor(a.scheduler, a.workers)
        except ExecutorError as e:
            print(f"{p.prog} sweep: {e}", file=sys.stderr)
            return 2
        with executor:
            rows = q_sweep(a.kind, [float(x) for x in a.q.split(",")],
                           [int(x) for x in a.seeds.split(",")], executor, a.pictures,
                           key=a.key, **way)
        if a.json:
            with open(a.json, "w") as fh:
                json.dump(rows, fh, indent=1, default=str)
        for row in summarise_sweep(rows):
            print(json.dumps(row))
    elif a.cmd == "run":
        err = _output_problem("--picture", a.picture, a.overwrite, inputs=[a.scenario])
        if err:
            print(f"{p.prog} run: {err}", file=sys.stderr)
            return 2
        kw = {} if a.q is None else {"q": a.q}
        out = run_trail_scenario(a.scenario, a.duration, a.seed, a.picture, progress=True,
                                 **kw)
        out.pop("run")
        print(json.dumps(out, indent=1, default=str))
    else:
        for row in bench_trail([int(x) for x in a.sizes.split(",")],
                               strides=[int(x) for x in a.strides.split(",")]):
            print(json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
