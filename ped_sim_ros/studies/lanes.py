"""Lanes in counterflow ([HMS94] Fig. 2): ``ped-sim experiment lanes``; order
parameters ``metrics.band_index`` and ``metrics.lane_order``."""
from __future__ import annotations

import numpy as np

from ped_sim_ros.core import metrics
from ped_sim_ros.core.params import SocialForceParams
from ped_sim_ros.studies.criteria import LANES_MIN_PHI, LANES_MIN_Y
from ped_sim_ros.studies.executor import Executor, opened
from ped_sim_ros.studies.figures import new_figure, save, snapshot
from ped_sim_ros.studies.scenes import lanes_data, run_scene, scenario_params
from ped_sim_ros.studies.sets import params_summary, set_name, variants
from ped_sim_ros.studies.stats import spread


def lanes_run(params: SocialForceParams, seed: int, duration: float = 180.0,
              sample: float = 2.0, n_each: int | None = None,
              t_from: float = 60.0) -> dict:
    """Bidirectional periodic corridor: band index Y (metrics.band_index) and Rex-Loewen
    Phi (metrics.lane_order, Delta = 0.6 m) every ``sample`` s; their means over
    [t_from, duration] and their values at t = 0 (random placement)."""
    d = lanes_data(n_each)
    run = run_scene(d, params, seed)
    s = run.sim.state
    W = d["world"]["bounds"][3]
    t, Y, Phi, va = [], [], [], []

    def measure():
        dirn = np.where(s.flow == 0, 1, -1)
        t.append(round(run.sim.time, 6))
        Y.append(metrics.band_index(s.pos[:, 1], dirn, 0.0, W))
        Phi.append(metrics.lane_order(s.pos[:, 1], dirn))
        va.append(float(np.mean(s.vel[:, 0] * dirn)) if s.n else 0.0)
    measure()
    for _ in range(int(round(duration / sample))):
        run.advance(sample)
        measure()
    ta = np.asarray(t)
    m = ta >= t_from - 1e-9
    return {"seed": seed, "t": t, "Y": Y, "Phi": Phi, "v_along": va, "n": int(s.n),
            "density": s.n / (W * d["world"]["bounds"][2]),
            "Y_mean": float(np.mean(np.asarray(Y)[m])),
            "Phi_mean": float(np.mean(np.asarray(Phi)[m])),
            "Y0": Y[0], "Phi0": Phi[0], "v_mean": float(np.mean(np.asarray(va)[m]))}


def exp_lanes(seeds: int = 4, out: str | None = None, params: SocialForceParams | None = None,
              densities=(0.02, 0.05, 0.1, 0.2, 0.3, 0.45), density_seeds: int = 2,
              executor: Executor | None = None) -> dict:
    """Lanes in counterflow ([HMS94] Fig. 2): config/lanes.yaml with its parameters,
    against the control with the pedestrian repulsion off (V0 = 0), and the density
    dependence (normalised excess over the control at the same density)."""
    p = params or scenario_params("lanes")
    ctrl = p.replace(V0=0.0)
    var = variants(p)
    jobs = [{"params": q, "seed": s} for q in (p, ctrl) for s in range(1, seeds + 1)]
    jobs += [{"params": q, "seed": s} for q in var.values() for s in range(1, seeds + 1)]
    nv = len(var) * seeds
    for rho in densities:
        ne = max(2, int(round(rho * 500 / 2)))
        for q in (p, ctrl):
            for s in range(1, density_seeds + 1):
                jobs.append({"params": q, "seed": s, "n_each": ne})
    with opened(executor) as ex:
        res = ex.calls(lanes_run, jobs, "lanes")
    main, control = res[:seeds], res[seeds:2 * seeds]
    vres = res[2 * seeds:2 * seeds + nv]
    dens = []
    k = 2 * seeds + nv
    for rho in densities:
        a = res[k:k + density_seeds]
        b = res[k + density_seeds:k + 2 * density_seeds]
        k += 2 * density_seeds
        ym, yc = np.mean([r["Y_mean"] for r in a]), np.mean([r["Y_mean"] for r in b])
        pm, pc = np.mean([r["Phi_mean"] for r in a]), np.mean([r["Phi_mean"] for r in b])
        dens.append({"density": rho, "n": a[0]["n"], "Y": float(ym), "Y_control": float(yc),
                     "Phi": float(pm), "Phi_control": float(pc),
                     "Y_excess_norm": float((ym - yc) / (1 - yc)) if yc < 1 else 0.0,
                     "Phi_excess_norm": float((pm - pc) / (1 - pc)) if pc < 1 else 0.0})
    summ = {"Y": spread([r["Y_mean"] for r in main]),
            "Phi": spread([r["Phi_mean"] for r in main]),
            "Y0": spread([r["Y0"] for r in main]), "Phi0": spread([r["Phi0"] for r in main]),
            "Y_control": spread([r["Y_mean"] for r in control]),
            "Phi_control": spread([r["Phi_mean"] for r in control]),
            "v_along": spread([r["v_mean"] for r in main])}
    verdict = {
        "Y >= %.2f" % LANES_MIN_Y: summ["Y"]["mean"] >= LANES_MIN_Y,
        "Phi >= %.2f" % LANES_MIN_PHI: summ["Phi"]["mean"] >= LANES_MIN_PHI,
        "Phi >= 3 Phi_control": summ["Phi"]["mean"] >= 3 * summ["Phi_control"]["mean"],
        "every seed above every control seed (Y)":
            summ["Y"]["min"] > summ["Y_control"]["max"]}
    var_out = {name: {"params": params_summary(q),
                      "Y": spread([r["Y_mean"] for r in vres[i * seeds:(i + 1) * seeds]]),
                      "Phi": spread([r["Phi_mean"] for r in vres[i * seeds:(i + 1) * seeds]])}
               for i, (name, q) in enumerate(var.items())}
    for v in var_out.values():
        v["verdict"] = {"Y >= %.2f" % LANES_MIN_Y: v["Y"]["mean"] >= LANES_MIN_Y,
                        "Phi >= %.2f" % LANES_MIN_PHI: v["Phi"]["mean"] >= LANES_MIN_PHI}
    out_d = {"name": "lanes", "params": params_summary(p), "set": set_name(p),
             "variants": var_out,
             "seeds": seeds, "duration_s": 180, "window_s": [60, 180],
             "summary": summ, "verdict": verdict, "density_sweep": dens,
             "per_seed": [{k: r[k] for k in ("seed", "Y_mean", "Phi_mean", "Y0", "Phi0")}
                          for r in main],
             "control_per_seed": [{k: r[k] for k in ("seed", "Y_mean", "Phi_mean")}
                                  for r in control]}
    out_d["figures"] = _fig_lanes(main, control, dens, p, out)
    return out_d


def _fig_lanes(main, control, dens, p, out):
    if not out:
        return []
    fig, ax = new_figure(1, 2, figsize=(9, 3.2))
    t = np.asarray(main[0]["t"])
    for runs, lab, ls in ((main, "social force", "-"), (control, "control V0 = 0", "--")):
        Y = np.mean([r["Y"] for r in runs], axis=0)
        P = np.mean([r["Phi"] for r in runs], axis=0)
        ax[0].plot(t, Y, "C0" + ls, label=f"band index Y, {lab}")
        ax[0].plot(t, P, "C1" + ls, label=f"Rex-Loewen Phi, {lab}")
    ax[0].axvspan(60, 180, color="0.9", zorder=0)
    ax[0].set_xlabel("t [s]")
    ax[0].set_ylabel("order parameter")
    ax[0].set_ylim(0, 1)
    ax[0].legend(fontsize=6)
    ax[0].set_title(f"50 x 10 m, 75 + 75 walkers, {len(main)} seeds", fontsize=8)
    rho = [d["density"] for d in dens]
    ax[1].plot(rho, [d["Y_excess_norm"] for d in dens], "o-", label="Y")
    ax[1].plot(rho, [d["Phi_excess_norm"] for d in dens], "s-", label="Phi")
    ax[1].set_xlabel("density [1/m^2]")
    ax[1].set_ylabel("(X - X_control) / (1 - X_control)")
    ax[1].set_ylim(0, 1)
    ax[1].legend(fontsize=7)
    ax[1].set_title("segregation beyond the no-repulsion control", fontsize=8)
    figs = [save(fig, out, "lanes.png")]
    figs.append(snapshot(lanes_data(), p, 1, 180.0, out, "lanes_snapshot.png",
                         "lanes, t = 180 s, seed 1"))
    return figs
