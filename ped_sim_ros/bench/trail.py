"""Section ``trail``: ms per step with the trail field against the plain model, and the
trail kernels alone (core/trail.py)."""
from __future__ import annotations

import math
import time

import numpy as np

from ped_sim_ros.bench.scenes import corridor
from ped_sim_ros.core.params import TrailParams
from ped_sim_ros.core.trail import TrailField


def _bench_world(n: int, side: float, seed: int = 0, parallel: bool = True):
    """A square hall side x side (walls at y = 0 and y = side, periodic in x) with n
    walkers, half walking each way: the benchmark corridor, widened to fill the
    400 x 400 trail grid."""
    return corridor(n, 0.0, parallel=parallel, seed=seed, width=side, length=side)


def _time_steps(sim, steps: int, repeats: int = 5) -> float:
    """Best ms per step over ``repeats`` blocks of ``steps`` steps (the minimum: other
    processes on a shared 2-core machine only ever add time)."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.step(steps)
        out.append((time.perf_counter() - t0) / steps * 1e3)
    return float(np.min(out))


def _time_call(fn, reps: int, repeats: int = 5) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for m in range(reps):
            fn(m)
        best = min(best, (time.perf_counter() - t0) / reps * 1e3)
    return best


def bench_trail(sizes=(1000, 10000), grid=(400, 400), strides=(1, 4, 8),
                resolution: float = 0.25) -> list[dict]:
    """ms per step of the plain model vs the same crowd with the trail field on a
    ``grid`` (cells of ``resolution`` m, so a hall of grid * resolution m), for each
    ``stride``; the production and force kernels alone; overhead %. Target (issue 15,
    after 30 % in issue 4): trails add at most 15 % to the plain step time with their
    defaults. Times are the best of 5 blocks.
    The same crowd (seed) with and without trails; q = 0.001 keeps the crowds alike."""
    H, W = grid
    if H != W:
        raise ValueError(f"grid: expected a square grid, got {grid}")
    side = W * resolution
    rows = []
    for n in sizes:
        steps = max(10, min(100, int(1_000_000 / n)))
        plain = _bench_world(n, side)
        plain.step(5)
        t_plain = _time_steps(plain, steps)
        for k in strides:
            sim = _bench_world(n, side)
            tp = TrailParams(enabled=True, q=0.001, T=100.0, resolution=resolution,
                             stride=k)
            tf = TrailField.for_sim(sim, tp)
            sim.step(5)
            t_trail = _time_steps(sim, steps)
            # the kernels alone, on this crowd
            st = sim.state
            acc = np.zeros((st.n, 2))
            reps = max(5, steps // 4)
            t_prod = _time_call(lambda m: tf.produce(
                st.pos, st.vel, st.n, sim.params.dt, sim.params.step_time, st.id, m), reps)
            t_force = _time_call(lambda m: tf.add_force(st.raw("pos"), st.n, acc), reps)
            rows.append({"section": "trail", "n": n, "grid": f"{H}x{W}",
                         "resolution_m": resolution, "stride": k,
                         "ms_per_step_plain": round(t_plain, 3),
                         "ms_per_step_trail": round(t_trail, 3),
                         "overhead_pct": round(100.0 * (t_trail / t_plain - 1.0), 1),
                         "ms_production": round(t_prod, 3), "ms_force": round(t_force, 3),
                         "target_pct": 15.0})
    return rows
