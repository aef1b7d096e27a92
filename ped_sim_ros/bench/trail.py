"""Section ``trail``: ms per step with the trail field against the plain model, where the
trail's part of the step goes, and the trail kernels alone (core/trail.py).

The crowd is the benchmark corridor widened into a square hall at ``density`` (walls at
y = 0 and y = side, periodic in x), with a parameter set of ``scenes.PARAM_SETS`` (the
package defaults unless told) and the trail's defaults but for q = 0.001 and T = 100 s
(the same crowd with and without trails) and ``stride``. Each (N, stride) is timed on
one thread by the process's CPU time and on all threads by the wall clock, in blocks
interleaved with the plain model's, the fastest block kept (other processes on a
shared machine only ever add time). The trail's part of the step is split into

  trail_force       the lookup of -grad V_tr at every walker and the snapshot of the
                    state whose footprints are booked after the step (``extra_forces``)
  trail_production  the footprints, the usage counts, the decay (``post_step``)

Target (issue 15): the trail with its default settings (``default_settings``: stride 1)
adds at most 15 % to the plain step at 10,000 walkers.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ped_sim_ros.bench.scenes import corridor
from ped_sim_ros.core.params import TrailParams
from ped_sim_ros.core.step_clock import StepClock
from ped_sim_ros.core.trail import TrailField

#: issue 15: what the trail may add to a step at 10,000 walkers, per cent
TARGET_PCT = 15.0


def _bench_world(n: int, side: float, seed: int = 0, parallel: bool = True,
                 params: str = "default"):
    """A square hall side x side (walls at y = 0 and y = side, periodic in x) with n
    walkers, half walking each way: the benchmark corridor, widened."""
    return corridor(n, 0.0, parallel=parallel, seed=seed, width=side, length=side,
                    params=params)


def hall_side(n: int, density: float, resolution: float) -> float:
    """The side of the hall holding n walkers at ``density``, a whole number of trail
    cells (a periodic grid needs it)."""
    return max(round(math.sqrt(n / density) / resolution), 4) * resolution


def _clock(parallel: bool):
    # one thread: the process's CPU time; all threads: the wall clock (CPU time would
    # add up the threads)
    return time.perf_counter if parallel else time.process_time


def _time_steps(sims: dict, steps: int, parallel: bool, repeats: int = 5) -> dict:
    """Best ms per step of each simulation over ``repeats`` blocks of ``steps`` steps,
    the blocks of the simulations interleaved."""
    clock = _clock(parallel)
    best = {k: math.inf for k in sims}
    for _ in range(repeats):
        for k, sim in sims.items():
            t0 = clock()
            sim.step(steps)
            best[k] = min(best[k], (clock() - t0) / steps * 1e3)
    return best


def _time_call(fn, reps: int, parallel: bool, repeats: int = 5) -> float:
    clock = _clock(parallel)
    best = math.inf
    for _ in range(repeats):
        t0 = clock()
        for m in range(reps):
            fn(m)
        best = min(best, (clock() - t0) / reps * 1e3)
    return best


def trail_shares(sim, steps: int) -> dict:
    """Per cent of a trail step in the trail's two parts and in the rest (the model)."""
    sim.timings = StepClock()
    sim.step(steps)
    c, sim.timings = sim.timings, None
    force = c.seconds.get("extra_forces", 0.0)
    prod = c.seconds.get("post_step", 0.0)
    return {"trail_force": round(100.0 * force / c.total, 1),
            "trail_production": round(100.0 * prod / c.total, 1),
            "model": round(100.0 * (c.total - force - prod) / c.total, 1)}


def bench_trail(sizes=(1000, 10000), grid=None, strides=(1, 2, 4, 8),
                resolution: float = 0.25, density: float = 1.0,
                params: str = "default", threads=(1, "all")) -> list[dict]:
    """ms per step of the plain model vs the same crowd with the trail field, for each
    N of ``sizes`` and each ``stride``, on one thread and on all (``threads``); the
    trail's shares of its step; the production and force kernels alone; overhead %.
    The hall holds N at ``density`` (at 1 /m^2 10,000 walkers fill a 400 x 400 grid of
    0.25 m, the grid of the earlier figures); ``grid`` (H, W), square, fixes the hall
    at W * resolution instead, for every N."""
    default_stride = TrailParams().stride
    rows = []
    for n in sizes:
        if grid is not None:
            H, W = grid
            if H != W:
                raise ValueError(f"grid: expected a square grid, got {grid}")
            side = W * resolution
        else:
            side = hall_side(n, density, resolution)
        steps = max(10, min(100, int(1_000_000 / n)))
        for th in threads:
            parallel = th != 1
            sims = {"plain": _bench_world(n, side, parallel=parallel, params=params)}
            fields = {}
            for k in strides:
                sim = _bench_world(n, side, parallel=parallel, params=params)
                tp = TrailParams(enabled=True, q=0.001, T=100.0, resolution=resolution,
                                 stride=k)
                fields[k] = TrailField.for_sim(sim, tp)
                sims[k] = sim
            for sim in sims.values():
                sim.step(5)
            best = _time_steps(sims, steps, parallel)
            for k in strides:
                sim, tf = sims[k], fields[k]
                share = trail_shares(sim, steps)
                # the kernels alone, on this crowd
                st = sim.state
                acc = np.zeros((st.n, 2))
                reps = max(5, steps // 4)
                t_prod = _time_call(lambda m: tf.produce(
                    st.pos, st.vel, st.n, sim.params.dt, sim.params.step_time, st.id, m),
                    reps, parallel)
                t_force = _time_call(lambda m: tf.add_force(st.raw("pos"), st.n, acc),
                                     reps, parallel)
                H, W = tf.shape
                rows.append({
                    "section": "trail", "n": n, "density": round(n / side ** 2, 3),
                    "params": params, "grid": f"{H}x{W}", "resolution_m": resolution,
                    "stride": k, "default_settings": k == default_stride,
                    "threads": th, "clock": "wall" if parallel else "cpu",
                    "ms_per_step_plain": round(best["plain"], 3),
                    "ms_per_step_trail": round(best[k], 3),
                    "overhead_pct": round(100.0 * (best[k] / best["plain"] - 1.0), 1),
                    "share_of_trail_step_pct": share,
                    "ms_production": round(t_prod, 3), "ms_force": round(t_force, 3),
                    "target_pct": TARGET_PCT})
    return rows
