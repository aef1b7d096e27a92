"""Section ``lattice``: wall time of the paper's Fig. 5 run of the non-directed model
(100 walkers, 5000 steps, 100 x 100) after JIT."""
from __future__ import annotations

import time

import numpy as np

from ped_sim_ros.core.lattice import LatticeModel
from ped_sim_ros.core.lattice_params import LatticeParams


def bench_lattice(repeats: int = 5) -> dict:
    """``ped-sim bench --only lattice``: :func:`benchmark` of the paper's run."""
    return {"section": "lattice", **benchmark(repeats)}


def benchmark(repeats: int = 5, params: LatticeParams | None = None) -> dict:
    """Wall time of the paper's run (100 walkers, 5000 steps, 100 x 100) after JIT."""
    params = params or LatticeParams()
    t0 = time.perf_counter()
    LatticeModel(params.replace(steps=2)).run()
    jit = time.perf_counter() - t0
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        LatticeModel(params.replace(seed=params.seed + r)).run()
        times.append(time.perf_counter() - t0)
    ws = params.n_walkers * params.steps
    return {"case": f"lattice {params.size[0]}x{params.size[1]}, {params.n_walkers} walkers, "
                    f"{params.steps} steps", "first_call_s": jit,
            "median_s": float(np.median(times)), "min_s": float(min(times)),
            "walker_steps_per_s": ws / float(np.median(times))}
