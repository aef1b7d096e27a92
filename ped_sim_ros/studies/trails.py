"""Trails (way systems): ``ped-sim experiment trails``; lambda against q (the paper's
trail force, Eq. V_tot) and against the attractiveness kappa (HKM97's direction
coupling) for the triangle and the square (``studies.way_systems``, docs/trails.md).

The direction coupling's sweeps use ``sideways: true`` [P], which is not in HKM97 (only
the part of grad G_vis across the walker's own direction turns it, so trails never
pull a walker back); the triangle is swept with HKM97's full gradient too (``sideways:
false``), beside it."""
from __future__ import annotations

import os

from ped_sim_ros.studies.executor import Executor, opened
from ped_sim_ros.studies.figures import shrink_png
from ped_sim_ros.studies.way_systems.run import run_trail_scenario
from ped_sim_ros.studies.way_systems.scenarios import way_system_scenario
from ped_sim_ros.studies.way_systems.sweep import q_sweep, summarise_sweep

TRAIL_SWEEPS = {
    # (kind, coupling): (sweep key, values, extra way-system settings). The values span
    # the ranges measured in docs/trails.md: q up to just below the collapse for the
    # paper's force coupling, kappa from 0 to the Steiner star for the HKM97 one.
    ("triangle", "force"): ("q", (0.001, 0.004, 0.012), {}),
    ("square", "force"): ("q", (0.001, 0.004, 0.006), {}),
    ("triangle", "direction"): ("attractiveness", (0.0, 100.0, 400.0, 800.0),
                                {"coupling": "direction", "sideways": True,
                                 "duration": 1500.0}),
    ("square", "direction"): ("attractiveness", (0.0, 50.0, 100.0),
                              {"coupling": "direction", "sideways": True,
                               "duration": 1500.0}),
    # HKM97 as written (the full gradient), beside the sideways variant above
    ("triangle", "direction, HKM97"): ("attractiveness", (0.0, 20.0, 100.0, 400.0),
                                       {"coupling": "direction", "sideways": False,
                                        "duration": 1500.0}),
}


def exp_trails(seeds: int = 2, out: str | None = None,
               executor: Executor | None = None) -> dict:
    """Way systems with trails: ``q_sweep`` of each entry of TRAIL_SWEEPS, and a picture
    of each direction-coupling sweep at its largest kappa (seed 1)."""
    summary = []
    with opened(executor) as ex:
        for (kind, _), (key, vals, way) in TRAIL_SWEEPS.items():
            rows = q_sweep(kind, qs=vals, seeds=tuple(range(1, seeds + 1)), executor=ex,
                           key=key, **way)
            summary.append({"kind": kind, "coupling": way.get("coupling", "force"),
                            "sideways": bool(way.get("sideways", False)), "key": key,
                            "rows": summarise_sweep(rows)})
    figs, errors = [], []
    if out:
        os.makedirs(out, exist_ok=True)
        for (kind, _), (key, vals, way) in TRAIL_SWEEPS.items():
            if not way.get("sideways"):      # pictures: the sweeps that reach the star
                continue
            try:
                sc = way_system_scenario(kind, seed=1, **{**way, key: vals[-1]})
                path = os.path.join(out, f"trails_{kind}.png")
                run_trail_scenario(sc, picture=path)
                shrink_png(path, 500)
                figs.append(path)
            except Exception as e:  # a picture must not hide the measurements
                errors.append(f"{kind}: {type(e).__name__}: {e}")
    return {"name": "trails", "seeds": seeds, "summary": summary, "figures": figs,
            "picture_errors": errors,
            "reference": "HKM97: direct way system (lambda = 1) for weak trails, towards "
                         "the minimal one (lambda = 0) for strong ones"}
