"""Measure the bytes per item of ``limits``' memory model (peak RSS of child processes).

    python -m ped_sim_ros.scenario.memory_probe [--json] [probe name part]

Each probe runs a small workload twice in fresh processes, at two sizes, and reports
(peak RSS at the larger - at the smaller) / (difference in items): bytes per walker,
per route-field cell, per trail cell (force and direction coupling), per map image
cell, per ROS map-topic cell and obstacle vertex, per lattice site. Peak RSS is the
child's own ``ru_maxrss``, so numba's allocations count too. docs/limits.md has the
numbers this printed; ``limits`` uses them rounded up.
"""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap

_PRELUDE = """
import resource, sys, numpy as np
from ped_sim_ros.scenario import scenario_from_dict
def peak():
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    vm = [int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith("VmPeak")]
    print(rss, vm[0] if vm else rss)
"""


def _run(code: str) -> tuple[int, int]:
    """(peak RSS, peak virtual size) in bytes of a child running ``code``."""
    out = subprocess.run([sys.executable, "-c", _PRELUDE + textwrap.dedent(code)],
                         capture_output=True, text=True, timeout=600)
    if out.returncode != 0:
        raise RuntimeError(out.stderr.strip().splitlines()[-1] if out.stderr else "failed")
    rss, vm = out.stdout.strip().splitlines()[-1].split()
    return int(rss), int(vm)


def _headless(d: str, seconds: float = 1.0) -> str:
    return f"""
from ped_sim_ros.cli.run import run_headless
sc = scenario_from_dict({d})
run_headless(sc, {seconds}, progress=False)
peak()
"""


def _open_world(n: int) -> str:
    return (f"{{'world': {{'bounds': [0, 0, 200, 200]}}, 'flows': [{{'source': {{'rect': "
            f"[0, 0, 200, 200]}}, 'direction': [1, 0], 'initial': {n}}}]}}")


def _walled(side: float, goals: int) -> str:
    flows = ", ".join(f"{{'name': 'f{i}', 'source': {{'rect': [1, 1, 5, 5]}}, 'goals': "
                      f"[{{'rect': [{side - 5 - i}, {side - 5}, {side - 4 - i}, {side - 4}]}}], "
                      f"'initial': 1}}" for i in range(goals))
    return (f"{{'world': {{'bounds': [0, 0, {side}, {side}], 'walls': [[[{side / 2}, 0], "
            f"[{side / 2}, {side * 0.8}]]]}}, 'flows': [{flows}]}}")


def _trail(side: float, res: float, coupling: str) -> str:
    return (f"{{'world': {{'bounds': [0, 0, {side}, {side}]}}, 'trail': {{'enabled': True, "
            f"'q': 1.0, 'resolution': {res}, 'coupling': '{coupling}', 'attractiveness': 1.0,"
            f" 'view_interval': 0.0}}, 'flows': [{{'source': {{'rect': [1, 1, 5, 5]}}, "
            f"'direction': [1, 0], 'initial': 10}}]}}")


def _map(n: int) -> str:
    return f"""
import tempfile, pathlib
from ped_sim_ros.core.maps import OccupancyMap, save_nav2_map
rng = np.random.default_rng(1)
data = np.where(rng.random(({n}, {n})) < 0.02, 100, 0).astype(np.int8)
d = pathlib.Path(tempfile.mkdtemp())
save_nav2_map(OccupancyMap(data, 0.1), d / "m.yaml")
del data
from ped_sim_ros.cli.run import run_headless
sc = scenario_from_dict({{'world': {{'map': str(d / 'm.yaml')}}, 'flows': [{{'source':
     {{'point': [0.55, 0.55]}}, 'direction': [1, 0], 'initial': 1}}]}})
run_headless(sc, 0.1, progress=False)
peak()
"""


def _ros_map(side: float, k: int) -> str:
    return f"""
from ped_sim_ros.core.maps import OccupancyMap
a = np.linspace(0, 2 * np.pi, {k}, endpoint=False)
poly = np.stack([{side / 2} + 10 * np.cos(a), {side / 2} + 10 * np.sin(a)], 1)
OccupancyMap.from_geometry((0, 0, {side}, {side}), 0.1, np.zeros((0, 4)),
                           [poly] if {k} else [])
peak()
"""


def _lattice(w: int) -> str:
    return f"""
from ped_sim_ros.studies.nondirected import run_lattice_scenario
run_lattice_scenario({{'model': 'active_walker', 'lattice': {{'size': [{w}, {w}],
                      'steps': 20}}}})
peak()
"""


def probes() -> list[tuple[str, str, str, float, float]]:
    """(name, code small, code large, items small, items large)."""
    rc = lambda s: (s / 0.2) ** 2
    return [
        ("walker (headless, open world)", _headless(_open_world(2_000)),
         _headless(_open_world(200_000)), 2_000, 200_000),
        ("route-field cell (one goal)", _headless(_walled(200, 1), 0.1),
         _headless(_walled(600, 1), 0.1), rc(200), rc(600)),
        ("route-field cell x goal (4 goals)", _headless(_walled(400, 1), 0.1),
         _headless(_walled(400, 5), 0.1), 1 * rc(400), 5 * rc(400)),
        ("trail cell (force)", _headless(_trail(200, 0.2, "force"), 0.5),
         _headless(_trail(200, 0.05, "force"), 0.5), (200 / 0.2) ** 2, (200 / 0.05) ** 2),
        ("trail cell (direction)", _headless(_trail(200, 0.2, "direction"), 0.5),
         _headless(_trail(200, 0.05, "direction"), 0.5), (200 / 0.2) ** 2, (200 / 0.05) ** 2),
        ("map image cell (load + outline)", _map(500), _map(3000), 500 ** 2, 3000 ** 2),
        ("ROS map-topic cell (walls only)", _ros_map(100, 0), _ros_map(300, 0),
         (100 / 0.1) ** 2, (300 / 0.1) ** 2),
        ("ROS map-topic cell x obstacle vertex", _ros_map(100, 8), _ros_map(100, 64),
         (100 / 0.1) ** 2 * 8, (100 / 0.1) ** 2 * 64),
        ("lattice site", _lattice(200), _lattice(2000), 200 ** 2, 2000 ** 2),
    ]


def measure(only: str | None = None) -> dict:
    """Run the probes (those whose name contains ``only``); bytes per item from the
    peak RSS (pages touched) and from the peak virtual size (pages allocated: np.zeros
    is calloc, whose pages count in RSS only once written)."""
    rows = {}
    for name, small, large, n0, n1 in probes():
        if only and only not in name:
            continue
        (r0, v0), (r1, v1) = _run(small), _run(large)
        rows[name] = {"rss_bytes_per_item": (r1 - r0) / (n1 - n0),
                      "vm_bytes_per_item": (v1 - v0) / (n1 - n0),
                      "peak_rss": [r0, r1], "peak_vm": [v0, v1], "items": [n0, n1]}
        print(f"{name:40s} RSS {(r1 - r0) / (n1 - n0):8.1f} B  VM {(v1 - v0) / (n1 - n0):8.1f} B"
              f"  (RSS {r0 / 2**20:.0f} -> {r1 / 2**20:.0f} MiB, VM {v0 / 2**20:.0f} -> "
              f"{v1 / 2**20:.0f} MiB)", file=sys.stderr)
    if not only:
        r, v = _run(_headless(_open_world(10), 0.5))
        rows["base (tiny headless run)"] = {"peak_rss": r, "peak_vm": v}
        print(f"base: RSS {r / 2**20:.0f} MiB, VM {v / 2**20:.0f} MiB", file=sys.stderr)
    return rows


def main(argv=None) -> int:
    argv = list(argv or [])
    only = next((a for a in argv if not a.startswith("--")), None)
    res = measure(only)
    if argv and "--json" in argv:
        print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
