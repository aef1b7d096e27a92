"""Section ``core``: ms per step of the social force model in the benchmark corridor."""
from __future__ import annotations

import resource
import time

from ped_sim_ros.bench.cases import run_case, steps_for
from ped_sim_ros.bench.scenes import corridor


def core_case(n: int, density: float, parallel: bool) -> dict:
    """One timing case, run in this process (``cases.run_case`` puts it in a fresh one)."""
    sim = corridor(n, density, parallel)
    sim.step(3)  # JIT (cached on disk after the first run) and first contacts
    steps = steps_for(n)
    t0 = time.perf_counter()
    sim.step(steps)
    dt = (time.perf_counter() - t0) / steps
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {"n": n, "density": density, "threads": "all" if parallel else 1,
            "ms_per_step": round(dt * 1e3, 3), "steps_per_s": round(1.0 / dt, 1),
            "sim_s_per_wall_s": round(sim.params.dt / dt, 2), "steps_timed": steps,
            "peak_rss_mb": round(rss, 1)}


def bench_core(quick: bool = False) -> list[dict]:
    sizes = (1000, 10000) if quick else (1000, 10000, 100000)
    rows = []
    for density in (0.5, 2.0):
        for n in sizes:
            for parallel in (False, True):
                rows.append(run_case("core", n, density, int(parallel)))
    return rows
