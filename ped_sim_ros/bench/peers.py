"""Section ``peers``: the benchmark corridor in JuPedSim's SocialForceModel and in
PySocialForce (the extra ``bench``), beside ours at the same N."""
from __future__ import annotations

import os
import resource
import tempfile
import time

import numpy as np

from ped_sim_ros.bench.cases import run_case, steps_for
from ped_sim_ros.bench.core import on_all_cores
from ped_sim_ros.bench.scenes import CORRIDOR_WIDTH


def jupedsim_case(n: int, density: float) -> dict:
    import jupedsim as jps  # optional: the extra [bench]
    W = CORRIDOR_WIDTH
    L = n / (density * W)
    geo = [(0, 0), (L, 0), (L, W), (0, W)]
    sim = jps.Simulation(model=jps.SocialForceModel(), geometry=geo, dt=0.01)
    wl = sim.add_waypoint_stage((0.5, W / 2), 0.5)
    wr = sim.add_waypoint_stage((L - 0.5, W / 2), 0.5)
    jl = sim.add_journey(jps.JourneyDescription([wl]))
    jr = sim.add_journey(jps.JourneyDescription([wr]))
    rng = np.random.default_rng(0)
    # jupedsim refuses overlapping agents: place on a jittered lattice at that density
    nx = int(np.ceil(np.sqrt(n * L / W)))
    ny = int(np.ceil(n / nx))
    xs = (np.arange(nx) + 0.5) * L / nx
    ys = 0.4 + (np.arange(ny) + 0.5) * (W - 0.8) / ny
    gx, gy = np.meshgrid(xs, ys)
    pts = np.column_stack([gx.ravel(), gy.ravel()])[:n]
    for k, (x, y) in enumerate(pts):
        right = k % 2 == 0
        sim.add_agent(jps.SocialForceModelAgentParameters(
            position=(float(x), float(y)), orientation=(1.0 if right else -1.0, 0.0),
            journey_id=jr if right else jl, stage_id=wr if right else wl,
            desired_speed=float(np.clip(rng.normal(1.34, 0.26), 0.5, 2.2)), radius=0.2))
    for _ in range(3):
        sim.iterate()
    steps = steps_for(n)
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.iterate()
    dt = (time.perf_counter() - t0) / steps
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {"peer": "jupedsim " + jps.__version__ + " SocialForceModel", "n": n,
            "density": density, "ms_per_step": round(dt * 1e3, 3), "model_dt_s": 0.01,
            "ms_per_sim_s": round(dt * 1e3 / 0.01, 1), "peak_rss_mb": round(rss, 1)}


def _import_pysocialforce():
    """pysocialforce, imported in a temporary directory: on import it opens a log file,
    file.log, in the working directory (pysocialforce/utils/logging.py), which would
    otherwise be left in the user's directory (and was once committed from ours)."""
    here = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)
        try:
            import pysocialforce  # optional: the extra [bench]
        finally:
            os.chdir(here)
    return pysocialforce


def pysocialforce_case(n: int, density: float) -> dict:
    psf = _import_pysocialforce()
    W = CORRIDOR_WIDTH
    L = n / (density * W)
    rng = np.random.default_rng(0)
    st = np.zeros((n, 6))
    st[:, 0] = rng.uniform(0, L, n)
    st[:, 1] = rng.uniform(0.3, W - 0.3, n)
    right = np.arange(n) % 2 == 0
    st[:, 2] = np.where(right, 1.0, -1.0)
    st[:, 4] = np.where(right, L + 10, -10)
    st[:, 5] = st[:, 1]
    s = psf.Simulator(st, obstacles=[(0, L, 0, 0), (0, L, W, W)])
    s.step(1)
    steps = 2 if n > 500 else 5
    t0 = time.perf_counter()
    s.step(steps)
    dt = (time.perf_counter() - t0) / steps
    return {"peer": "pysocialforce", "n": n, "density": density,
            "ms_per_step": round(dt * 1e3, 1), "model_dt_s": 0.4,
            "ms_per_sim_s": round(dt * 1e3 / 0.4, 1)}


def ratios(rows: list[dict]) -> list[dict]:
    """For every peer row, how many times slower the peer is than ours at the same N and
    density, per step and per simulated second (each simulator with its own time step),
    against ours on one thread and on all."""
    ours = {(r["n"], r["density"], on_all_cores(r)): r for r in rows
            if "peer" not in r and "ms_per_step" in r}
    out = []
    for r in rows:
        if "peer" not in r or "ms_per_step" not in r:
            continue
        row = {"vs": r["peer"], "n": r["n"], "density": r["density"]}
        for par, tag in ((False, "one_thread"), (True, "all_threads")):
            o = ours.get((r["n"], r["density"], par))
            if o is None:
                continue
            row[f"per_step_{tag}"] = round(r["ms_per_step"] / o["ms_per_step"], 1)
            row[f"per_sim_s_{tag}"] = round(r["ms_per_sim_s"] / o["ms_per_sim_s"], 1)
        out.append(row)
    return out


def bench_peers(quick: bool = False) -> list[dict]:
    """The corridor at 1 walker/m^2 in each peer and in ours (one thread and all; ours
    with the hm95 set, the published values the peers implement), then the ratios
    (``ratios``)."""
    rows = []
    sizes = (1000, 10000) if quick else (1000, 10000, 50000, 100000)
    for n in sizes:
        rows.append(run_case("jupedsim", n, 1.0))
        rows.append(run_case("core", n, 1.0, 0, "hm95"))
        rows.append(run_case("core", n, 1.0, 1, "hm95"))
    for n in (500, 2000):  # O(N^2): larger N take minutes per step
        rows.append(run_case("pysocialforce", n, 1.0))
        rows.append(run_case("core", n, 1.0, 0, "hm95"))
        rows.append(run_case("core", n, 1.0, 1, "hm95"))
    return rows + ratios(rows)
