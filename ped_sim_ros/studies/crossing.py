"""Roundabout traffic at an intersection ([HMS94] Fig. 4): ``ped-sim experiment
crossing``; the persistence of the rotation order parameter (``metrics.rotation_order``,
``metrics.correlation_time``) against the time a walker spends in the crossing."""
from __future__ import annotations

import math

import numpy as np

from ped_sim_ros.core import metrics
from ped_sim_ros.core.params import SocialForceParams
from ped_sim_ros.studies.criteria import ROUND_MIN_RATIO
from ped_sim_ros.studies.executor import Executor, opened
from ped_sim_ros.studies.figures import new_figure, save, snapshot
from ped_sim_ros.studies.scenes import (crossing_data, crossing_geometry, run_scene,
                                        scenario_dict, scenario_params)
from ped_sim_ros.studies.sets import (CALIBRATED, make_params, params_summary, set_name,
                                      variants)
from ped_sim_ros.studies.stats import spread


def crossing_run(params: SocialForceParams, seed: int, duration: float = 600.0,
                 sample: float = 0.5, t_from: float = 60.0, window: float = 10.0,
                 width: float = 4.0, rate: float | None = None, flows=None) -> dict:
    """Four flows crossing: the rotation order parameter Omega (metrics.rotation_order)
    of the walkers inside the crossing square every ``sample`` s, the lane side of the
    counterflows in the arms (metrics.lane_chirality, 1-12 m beyond the square), and

    * tau: correlation time of Omega(t) after ``t_from`` (metrics.correlation_time);
    * dwell: mean time a walker spends in the square = <walkers in it> x time /
      distinct walkers seen in it (Little's law);
    * ratio = tau / dwell: > 1 means the rotation outlives the walkers that make it
      (collective roundabout traffic); walkers crossing independently give ~0.5;
    * windows: Omega averaged over ``window`` s; their rms, share with |.| >= 0.3 and
      the number of sign changes between consecutive windows (changes of the sense)."""
    d = crossing_data(width, rate=rate, flows=flows)
    c, h = crossing_geometry(d)
    run = run_scene(d, params, seed)
    s = run.sim.state
    names = [f["name"] for f in d["flows"]]
    ex = np.array([{"east": 1, "west": -1}.get(n, 0) for n in names], float)
    ey = np.array([{"north": 1, "south": -1}.get(n, 0) for n in names], float)
    t, om, cnt, ntot, chi_e, chi_n = [], [], [], [], [], []
    seen = set()
    for _ in range(int(round(duration / sample))):
        run.advance(sample)
        run.sim.drain_removed()
        p, v = s.pos, s.vel
        inside = (np.abs(p[:, 0] - c[0]) < h) & (np.abs(p[:, 1] - c[1]) < h)
        o, _k = metrics.rotation_order(p[inside], v[inside], c, math.inf)
        e = np.column_stack([ex[s.flow], ey[s.flow]])
        ce, cn, _, _ = metrics.lane_chirality(p, e, c, h, h + 1.0, h + 12.0)
        t.append(round(run.sim.time, 3))
        om.append(o)
        cnt.append(int(inside.sum()))
        ntot.append(int(s.n))
        chi_e.append(ce)
        chi_n.append(cn)
        if run.sim.time > t_from:
            seen.update(s.id[inside].tolist())
    ta, oa = np.asarray(t), np.asarray(om)
    m = ta > t_from
    tau = metrics.correlation_time(oa[m], sample)
    span = float(ta[m][-1] - ta[m][0] + sample) if m.any() else 0.0
    dwell = float(np.mean(np.asarray(cnt)[m]) * span / max(len(seen), 1))
    nw = int(span // window)
    wins = np.array([float(np.mean(oa[m][(ta[m] > t_from + k * window) &
                                         (ta[m] <= t_from + (k + 1) * window)]))
                     for k in range(nw)])
    return {"seed": seed, "t": t, "Omega": om, "count": cnt, "n_total": ntot,
            "chi_ew": chi_e, "chi_ns": chi_n, "tau": tau, "dwell": dwell,
            "ratio": tau / dwell if dwell > 0 else 0.0,
            "windows": [round(float(w), 3) for w in wins],
            "rms_window": float(np.sqrt(np.mean(wins ** 2))) if nw else 0.0,
            "share_ge_0.3": float(np.mean(np.abs(wins) >= 0.3)) if nw else 0.0,
            "sign_changes": int(np.count_nonzero(np.diff(np.sign(wins)) != 0)),
            "walkers_mean": float(np.mean(np.asarray(ntot)[m])),
            "in_square_mean": float(np.mean(np.asarray(cnt)[m])),
            "crossed": len(seen),
            "omega_chirality_corr": float(np.corrcoef(
                oa[m], np.asarray(chi_e)[m] + np.asarray(chi_n)[m])[0, 1])
            if oa[m].std() > 0 else 0.0}


def _crossing_summary(rs) -> dict:
    return {k: spread([r[k] for r in rs]) for k in
            ("tau", "dwell", "ratio", "rms_window", "share_ge_0.3", "sign_changes",
             "walkers_mean", "in_square_mean", "omega_chirality_corr")}


def exp_crossing(seeds: int = 4, out: str | None = None,
                 params: SocialForceParams | None = None, duration: float = 600.0,
                 executor: Executor | None = None) -> dict:
    """Roundabout traffic at an intersection ([HMS94] Fig. 4): config/crossing.yaml with
    its parameters; controls: pedestrian repulsion off (V0 = 0), only two perpendicular
    flows (east, north: no counterflow), and the calibrated parameter set."""
    p = params or scenario_params("crossing")
    conds = {"four flows": {"params": p},
             "control: V0 = 0": {"params": p.replace(V0=0.0)},
             "control: two flows (east, north)": {"params": p, "flows": ["east", "north"]},
             "four flows, calibrated set": {"params": make_params(CALIBRATED)}}
    for name, q in variants(p).items():
        conds[f"four flows, {name} set"] = {"params": q}
    jobs = [{**kw, "seed": s, "duration": duration} for kw in conds.values()
            for s in range(1, seeds + 1)]
    with opened(executor) as ex:
        res = ex.calls(crossing_run, jobs, "crossing")
    out_c = {}
    for i, name in enumerate(conds):
        rs = res[i * seeds:(i + 1) * seeds]
        out_c[name] = {"summary": _crossing_summary(rs),
                       "per_seed": [{k: r[k] for k in ("seed", "tau", "dwell", "ratio",
                                                       "rms_window", "sign_changes",
                                                       "walkers_mean")} for r in rs]}
    main = out_c["four flows"]["summary"]
    ctrl_max = max(max(r["ratio"] for r in out_c[k]["per_seed"])
                   for k in ("control: V0 = 0", "control: two flows (east, north)"))
    verdict = {f"tau/dwell >= {ROUND_MIN_RATIO} (mean)": main["ratio"]["mean"]
               >= ROUND_MIN_RATIO,
               "tau/dwell above every control run": main["ratio"]["mean"] > ctrl_max,
               "sense of rotation changes (window sign changes >= 2)":
                   main["sign_changes"]["min"] >= 2}
    d = {"name": "crossing", "params": params_summary(p), "set": set_name(p),
         "seeds": seeds, "duration_s": duration, "rate_per_flow":
             [f["rate"] for f in scenario_dict("crossing")["flows"]][0],
         "conditions": out_c, "control_ratio_max": ctrl_max, "verdict": verdict}
    d["figures"] = _fig_crossing(res, conds, seeds, p, out)
    return d


def _fig_crossing(res, conds, seeds, p, out):
    if not out:
        return []
    fig, ax = new_figure(1, 2, figsize=(9, 3.2), gridspec_kw={"width_ratios": [2, 1]})
    main, ctrl = res[0], res[seeds]
    for r, col, lab in ((main, "C0", "four flows"), (ctrl, "C7", "control V0 = 0")):
        t = np.asarray(r["t"])
        o = np.asarray(r["Omega"])
        k = int(round(5.0 / (t[1] - t[0])))
        sm = np.convolve(o, np.ones(k) / k, mode="same")
        ax[0].plot(t, sm, color=col, lw=1, label=f"{lab} (5 s mean)")
    ax[0].axhline(0, color="k", lw=0.5)
    ax[0].set_xlabel("t [s]")
    ax[0].set_ylabel("rotation order Omega")
    ax[0].set_ylim(-1, 1)
    ax[0].legend(fontsize=6)
    ax[0].set_title("seed 1, walkers inside the crossing square", fontsize=8)
    names = list(conds)
    ratios = [[r["ratio"] for r in res[i * seeds:(i + 1) * seeds]] for i in range(len(names))]
    for i, rr in enumerate(ratios):
        ax[1].plot([i] * len(rr), rr, "o", color=f"C{i}", alpha=0.7)
        ax[1].plot([i - 0.25, i + 0.25], [np.mean(rr)] * 2, "k-")
    ax[1].axhline(ROUND_MIN_RATIO, color="k", ls=":", lw=1)
    ax[1].set_xticks(range(len(names)))
    short = {"four flows": "4 flows", "control: V0 = 0": "V0 = 0",
             "control: two flows (east, north)": "2 flows",
             "four flows, calibrated set": "calibr."}
    ax[1].set_xticklabels([short.get(n, n.replace("four flows, ", "").replace(" set", ""))
                           for n in names], fontsize=6, rotation=20)
    ax[1].set_ylabel("tau_Omega / dwell")
    ax[1].set_title("persistence of the rotation", fontsize=8)
    figs = [save(fig, out, "crossing.png")]
    # snapshot at the strongest rotation of seed 1 (centre of the window with max |.|)
    w = np.abs(np.asarray(main["windows"]))
    if len(w):
        k = int(np.argmax(w))
        t_snap = 60.0 + (k + 0.5) * 10.0
        figs.append(snapshot(crossing_data(), p, 1, t_snap, out, "crossing_snapshot.png",
                             f"crossing, seed 1, t = {t_snap:.0f} s (window Omega = "
                             f"{main['windows'][k]:+.2f})", view=(12, 12, 28, 28)))
    return figs


