"""Which parameter set reproduces which phenomenon: ``ped-sim experiment params``.

Every set of ``study_sets`` is judged by ``card`` against all criteria
(``studies.criteria``): lanes, the 1 m door, roundabouts, Weidmann's speeds and the
bottleneck flow, with shorter statistics than the single experiments. One card is one
job of the executor (its runs go one after another in one worker).
"""
from __future__ import annotations

import time

import numpy as np

from ped_sim_ros.studies.bottleneck import bottleneck_run
from ped_sim_ros.studies.criteria import (BN_RANGE, DOOR_MAX_Z, DOOR_MIN_PASSINGS,
                                          DOOR_MIN_REVERSALS, FD_MAX_ERR, FD_MAX_ERR_HIGH,
                                          LANES_MIN_PHI, LANES_MIN_Y, ROUND_MIN_RATIO)
from ped_sim_ros.studies.crossing import crossing_run
from ped_sim_ros.studies.door import door_run
from ped_sim_ros.studies.executor import Executor, opened
from ped_sim_ros.studies.fundamental import fd_curve, fd_run
from ped_sim_ros.studies.lanes import lanes_run
from ped_sim_ros.studies.sets import CALIBRATED, HM95, HM95_STEP04, make_params, params_summary


def card(overrides: dict, seeds: int = 2) -> dict:
    """One parameter set against every criterion (``studies.criteria``): lanes
    (lanes.yaml geometry), 1 m door, roundabouts (crossing.yaml geometry), Weidmann
    (4 densities), bottleneck J/b at 1.2 and 2.0 m. Runs serially (one process)."""
    p = make_params(overrides)
    t0 = time.perf_counter()
    la = [lanes_run(p, s) for s in range(1, seeds + 1)]
    do = [door_run(p, s, 1.0) for s in range(1, seeds + 1)]
    fd = [fd_run(p, s, r) for r in (0.5, 1.0, 1.5, 2.0) for s in range(1, seeds + 1)]
    fdr = fd_curve(p, seeds, (0.5, 1.0, 1.5, 2.0), fd)
    bn = {w: [bottleneck_run(p, s, w)["flow"] for s in range(1, seeds + 1)] for w in (1.2, 2.0)}
    cr = [crossing_run(p, s) for s in range(1, seeds + 1)]
    Y = float(np.mean([r["Y_mean"] for r in la]))
    Phi = float(np.mean([r["Phi_mean"] for r in la]))
    dn = float(np.mean([r["n"] for r in do]))
    drev = float(np.mean([r["reversals"] for r in do]))
    zmax = float(np.max([r["z"] for r in do]))
    spec = {w: float(np.mean(v)) / w for w, v in bn.items()}
    ratio = float(np.mean([r["ratio"] for r in cr])) if cr else None
    errs = [r["rel_err"] for r in fdr]
    ok = {"lanes": Y >= LANES_MIN_Y and Phi >= LANES_MIN_PHI,
          "door": dn >= DOOR_MIN_PASSINGS and drev >= DOOR_MIN_REVERSALS and
          float(np.mean([r["z"] for r in do])) <= DOOR_MAX_Z,
          "roundabout": ratio is not None and ratio >= ROUND_MIN_RATIO,
          "weidmann": all(abs(e) <= FD_MAX_ERR for e in errs[:3]) and
          abs(errs[3]) <= FD_MAX_ERR_HIGH,
          "bottleneck": all(np.isfinite(v) and BN_RANGE[0] <= v <= BN_RANGE[1]
                            for v in spec.values())}
    return {"overrides": overrides, "params": params_summary(p), "seeds": seeds,
            "Y": Y, "Phi": Phi, "door_passings": dn, "door_reversals": drev,
            "door_z_mean": float(np.mean([r["z"] for r in do])), "door_z_max": zmax,
            "fd_rel_err": errs, "fd_speed": [r["speed"] for r in fdr],
            "bn_specific": {str(w): v for w, v in spec.items()},
            "crossing_ratio": ratio,
            "crossing_walkers": float(np.mean([r["walkers_mean"] for r in cr])) if cr else None,
            "ok": ok, "score": int(sum(ok.values())), "wall_s": time.perf_counter() - t0}


def study_sets() -> list:
    """(label, overrides): the step-time sweep at the [HM95] values, the calibrated set
    and its one-at-a-time neighbours."""
    rows = [(f"HM95, step_time {st:g} s", {**HM95, "step_time": st})
            for st in (0.4, 0.7, 1.0, 1.5, 2.0)]
    rows += [("HM95, step 0.4 s, sigma 0.6 m", {**HM95_STEP04, "sigma": 0.6}),
             ("HM95, step 0.4 s, tau 1 s", {**HM95_STEP04, "tau": 1.0}),
             ("HM95, step 0.4 s, c 0.2", {**HM95_STEP04, "c": 0.2}),
             ("calibrated", CALIBRATED)]
    for k, vals in (("step_time", (0.6, 1.0)), ("V0", (2.1, 3.5)), ("c", (0.5, 0.2)),
                    ("R", (0.2, 0.15)), ("sigma", (0.35,)), ("tau", (0.7,))):
        for v in vals:
            rows.append((f"calibrated, {k} {v:g}", {**CALIBRATED, k: v}))
    return rows


def exp_params(seeds: int = 2, out: str | None = None,
               executor: Executor | None = None) -> dict:
    """Which parameter set reproduces which phenomenon: ``card`` for every set of
    ``study_sets``."""
    sets = study_sets()
    with opened(executor) as ex:
        cards = ex.calls(card, [{"overrides": ov, "seeds": seeds} for _, ov in sets],
                         "params")
    for (label, _), c in zip(sets, cards):
        c["label"] = label
    best = max(cards, key=lambda c: (c["score"], c["label"] == "calibrated"))
    d = {"name": "params", "seeds": seeds, "cards": cards, "best": best["label"],
         "all_pass": [c["label"] for c in cards if c["score"] == len(c["ok"])],
         "criteria": {"lanes": f"Y >= {LANES_MIN_Y} and Phi >= {LANES_MIN_PHI} (mean 60-180 s)",
                      "door": f"1 m door: passings >= {DOOR_MIN_PASSINGS}, reversals >= "
                              f"{DOOR_MIN_REVERSALS}, runs-test z <= {DOOR_MAX_Z} (means "
                              "over seeds)",
                      "roundabout": f"tau_Omega / dwell >= {ROUND_MIN_RATIO} (mean)",
                      "weidmann": f"|v/v_W - 1| <= {FD_MAX_ERR:.0%} at 0.5, 1, 1.5 /m^2, <= "
                                  f"{FD_MAX_ERR_HIGH:.0%} at 2 /m^2",
                      "bottleneck": f"J/b in [{BN_RANGE[0]}, {BN_RANGE[1]}] /(m s) at "
                                    "b = 1.2 and 2.0 m"}}
    d["figures"] = []
    return d


