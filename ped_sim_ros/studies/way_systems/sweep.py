"""Sweeps of a way-system setting (q, or the attractiveness kappa) over seeds, each run
a job of the studies' executor."""
from __future__ import annotations

import time

import numpy as np

from ped_sim_ros.studies.executor import Executor, opened
from ped_sim_ros.studies.way_systems.run import run_trail_scenario
from ped_sim_ros.studies.way_systems.scenarios import WAY_DEFAULTS, way_system_scenario


def q_sweep(kind: str = "triangle", qs=(0.001, 0.002, 0.004, 0.008, 0.012, 0.016, 0.024),
            seeds=(1, 2, 3), executor: Executor | None = None, pictures: str | None = None,
            key: str = "q", **way) -> list[dict]:
    """lambda (and the rest of ``trail_metrics``) for each value of ``key`` (a
    way-system setting: q, or attractiveness with coupling="direction") and seed, one
    job of ``executor`` each (default: local worker processes)."""
    if key not in WAY_DEFAULTS:
        raise ValueError(f"key: expected a way-system setting ({sorted(WAY_DEFAULTS)}), "
                         f"got {key!r}")
    jobs = [{"kind": kind, "key": key, "q": float(q), "seed": int(s), "way": way,
             "pictures": pictures} for q in qs for s in seeds]
    with opened(executor) as ex:
        return ex.calls(_sweep_case, jobs, f"{kind} {key}")


def _sweep_case(kind: str, key: str, q: float, seed: int, way: dict,
                pictures: str | None) -> dict:
    sc = way_system_scenario(kind, **{**way, key: q, "seed": seed})
    t0 = time.perf_counter()
    tag = "q" if key == "q" else "k" if key == "attractiveness" else key
    pic = f"{pictures}/{kind}_{tag}{q:g}_seed{seed}.png" if pictures else None
    out = run_trail_scenario(sc, picture=pic)
    out.pop("run")
    out["seed"] = seed
    out["sweep_key"] = key
    out["sweep_value"] = q
    out["wall_s"] = round(time.perf_counter() - t0, 2)
    return out


def summarise_sweep(rows) -> list[dict]:
    """Per q: mean and spread of lambda over the seeds that did not collapse, how many
    collapsed, contacts per walker and speed."""
    by_q: dict[float, list] = {}
    for r in rows:
        by_q.setdefault(r["sweep_value"], []).append(r)
    out = []
    for q in sorted(by_q):
        rs = by_q[q]
        ok = [r for r in rs if r.get("collapsed_at_s") is None]
        lam = [r["lambda"] for r in ok]
        out.append({"kind": rs[0]["kind"], rs[0]["sweep_key"]: q,
                    "seeds": len(rs),
                    "collapsed": len(rs) - len(ok),
                    "trail_force_scale": rs[0]["trail_force_scale"],
                    "lambda_mean": round(float(np.mean(lam)), 4) if lam else None,
                    "lambda_min": round(float(np.min(lam)), 4) if lam else None,
                    "lambda_max": round(float(np.max(lam)), 4) if lam else None,
                    "contacts_per_walker_s": round(float(np.mean(
                        [r["contacts_per_walker_s"] for r in rs])), 5),
                    "mean_speed": round(float(np.nanmean([r["mean_speed"] for r in ok])), 4)
                    if ok else None})
    return out
