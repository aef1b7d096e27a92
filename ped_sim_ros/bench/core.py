"""Section ``core``: ms per step of the social force model in the benchmark corridor.

Each case runs in a fresh process (``cases.run_case``), so its peak memory is its own.
It times blocks of ``Simulation.sort_every`` steps (each block holds one sort of the
state, so the sort is paid as in a long run) until ``budget_s`` of wall time or
``max_blocks`` blocks, and reports the *fastest* block: the machine is shared, and other
processes only ever add time; ``ms_per_step_median`` (the median block) beside it
says how much they added. Beside ms per step: ms per simulated second, ns per
walker and step, and where the step goes (``core.step_clock.StepClock``):

  list_build   the ellipse cell lists (neighbours.CellGrid.pack)
  pair_forces  the pair kernel without its border part (Eq3, Eq5-Eq7, robots)
  borders      the border part of the kernel (Eq4), from a second run of the kernel
               without borders on the same state (not part of the step's time)
  integration  integrator, wall guard, periodic wrap (integrate.advance)
  bookkeeping  the rest: sort by cell, desired directions, arrivals, hooks, Python

Every case runs with two parameter sets (``scenes.PARAM_SETS``, the row's ``params``):
``hm95``, the published values the earlier figures and the peers were measured with
(ellipse step time 2 s), and ``default``, the package defaults a user gets (step time
0.8 s, fluctuations on). ``summary`` adds, per set, the two-core speed-up at each N and
the cost of 100,000 walkers in units of 10,000, with the targets of issue 15 beside
them.
"""
from __future__ import annotations

import resource
import time

import numpy as np

from ped_sim_ros.bench.cases import run_case
from ped_sim_ros.bench.scenes import PARAM_SETS, corridor
from ped_sim_ros.core.step_clock import StepClock

#: issue 15: ms per step on both cores, (N, density) -> target
TARGETS_MS = {(10000, 0.5): 2.0, (10000, 2.0): 3.5, (100000, 0.5): 35.0,
              (100000, 2.0): 50.0}
#: issue 15: 100,000 at most this many times 10,000; two cores at least this much faster
TARGET_SCALING = 11.0
TARGET_SPEEDUP = 1.8
#: issue 15: peak resident memory at 100,000 walkers
TARGET_RSS_MB = 400.0


def _blocks(sim, steps: int, budget_s: float, max_blocks: int, split_borders: bool):
    """StepClocks of blocks of ``steps`` steps, at least 2, until the budget is spent."""
    out = []
    t_end = time.perf_counter() + budget_s
    while len(out) < max_blocks and (len(out) < 2 or time.perf_counter() < t_end):
        sim.timings = StepClock(split_borders=split_borders)
        sim.step(steps)
        out.append(sim.timings)
    sim.timings = None
    return out


def shares(clock: StepClock, border_fraction: float) -> dict:
    """Per cent of the step in each part (module docstring); border_fraction: the share
    of the kernel's time that its border part takes."""
    s = clock.seconds
    forces = s.get("forces", 0.0)
    parts = {"list_build": s.get("lists", 0.0),
             "pair_forces": forces * (1.0 - border_fraction),
             "borders": forces * border_fraction,
             "integration": s.get("integration", 0.0)}
    parts["bookkeeping"] = max(clock.total - sum(parts.values()), 0.0)
    return {k: round(100.0 * v / clock.total, 1) for k, v in parts.items()}


def core_case(n: int, density: float, parallel: bool, budget_s: float = 4.0,
              max_blocks: int = 50, params: str = "hm95") -> dict:
    """One timing case, run in this process (``cases.run_case`` puts it in a fresh one);
    ``params``: the name of a bench parameter set (``scenes.PARAM_SETS``)."""
    sim = corridor(n, density, parallel, params=params)
    sim.step(3)  # JIT (cached on disk after the first run) and first contacts
    steps = max(int(sim.sort_every), 1)
    timed = _blocks(sim, steps, budget_s, max_blocks, split_borders=False)
    best = min(timed, key=lambda c: c.total)
    split = _blocks(sim, steps, budget_s / 3, 5, split_borders=True)
    # the fastest block of each kernel: other processes only ever add time
    fb = min(c.seconds.get("forces_without_borders", 0.0) for c in split) / \
        max(min(c.seconds["forces"] for c in split), 1e-12)
    dt = best.total / best.steps
    # the median block too: on a shared machine (a VM whose neighbours come and go)
    # the spread between the two says how far the fastest block can be trusted
    med = float(np.median([c.total / c.steps for c in timed]))
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {"n": n, "density": density, "params": params, "parallel": bool(parallel),
            "threads": sim.threads(),
            "ms_per_step": round(dt * 1e3, 3),
            "ms_per_step_median": round(med * 1e3, 3),
            "ms_per_sim_s": round(dt * 1e3 / sim.params.dt, 2),
            "ns_per_walker": round(dt * 1e9 / n, 1),
            "steps_per_s": round(1.0 / dt, 1),
            "sim_s_per_wall_s": round(sim.params.dt / dt, 2),
            "share_pct": shares(best, max(0.0, 1.0 - fb)),
            "steps_timed": steps * len(timed), "blocks": len(timed),
            "peak_rss_mb": round(rss, 1)}


def on_all_cores(row: dict) -> bool:
    """Was the case run with ``parallel`` (all cores from ``parallel_min`` walkers on)?"""
    return bool(row.get("parallel", row.get("threads", 1) not in (1, "1")))


def params_of(row: dict) -> str:
    """The bench parameter set of a row (rows from before the field: hm95)."""
    return row.get("params", "hm95")


def summary(rows: list[dict]) -> list[dict]:
    """Per parameter set: the two-core speed-up per (N, density), the cost of 100,000
    walkers in units of 10,000 per density and thread count, and the targets of issue
    15 met or not."""
    out = []
    for ps in sorted({params_of(r) for r in rows if "ms_per_step" in r},
                     key=lambda p: (p != "hm95", p)):
        out += _summary_of([r for r in rows if "ms_per_step" in r and params_of(r) == ps],
                           ps)
    return out


def _summary_of(rows: list[dict], ps: str) -> list[dict]:
    by = {(r["n"], r["density"], on_all_cores(r)): r for r in rows}
    out = []
    for (n, d, par), r in sorted(by.items()):
        if not par or (n, d, False) not in by:
            continue
        one = by[(n, d, False)]["ms_per_step"]
        row = {"n": n, "density": d, "params": ps, "ms_one_thread": one,
               "ms_all_threads": r["ms_per_step"],
               "speedup": round(one / r["ms_per_step"], 2)}
        if "ms_per_step_median" in r:     # bench JSON from before has no median
            row["ms_all_threads_median"] = r["ms_per_step_median"]
        if (n, d) in TARGETS_MS:
            row["target_ms"] = TARGETS_MS[(n, d)]
            row["meets_ms"] = r["ms_per_step"] <= TARGETS_MS[(n, d)]
            row["target_speedup"] = TARGET_SPEEDUP
            row["meets_speedup"] = row["speedup"] >= TARGET_SPEEDUP
        if n == 100000:
            row["target_rss_mb"] = TARGET_RSS_MB
            row["meets_rss"] = max(r["peak_rss_mb"], by[(n, d, False)]["peak_rss_mb"]) \
                < TARGET_RSS_MB
        out.append(row)
    for (n, d, par), r in sorted(by.items()):
        if n == 100000 and (10000, d, par) in by:
            ratio = r["ms_per_step"] / by[(10000, d, par)]["ms_per_step"]
            out.append({"scaling": "100,000 / 10,000", "density": d, "params": ps,
                        "threads": "all" if par else 1, "ratio": round(ratio, 2),
                        "target": TARGET_SCALING, "meets": ratio <= TARGET_SCALING})
    return out


def bench_core(quick: bool = False, param_sets=PARAM_SETS) -> list[dict]:
    """Every (set, density, N, threads) case in a fresh process, then ``summary``."""
    sizes = (1000, 10000) if quick else (1000, 10000, 100000)
    rows = []
    for ps in param_sets:
        for density in (0.5, 2.0):
            for n in sizes:
                for parallel in (False, True):
                    rows.append(run_case("core", n, density, int(parallel), ps))
    return rows + summary(rows)
