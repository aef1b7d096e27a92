"""Fundamental diagram against Weidmann (1993): ``ped-sim experiment fundamental``;
speed against density in a periodic unidirectional corridor for the parameter sets,
measured with PedPy (the optional extra ``analysis``): classic density and mean speed
(the curve judged against Weidmann) and Voronoi density and speed beside them, in a
measurement area 1 m off the walls (trajectories/pedpy_metrics.py)."""
from __future__ import annotations

import numpy as np

from ped_sim_ros.core import metrics
from ped_sim_ros.core.params import SocialForceParams
from ped_sim_ros.studies.criteria import FD_MAX_ERR, FD_MAX_ERR_HIGH
from ped_sim_ros.studies.executor import Executor, opened
from ped_sim_ros.studies.figures import new_figure, save
from ped_sim_ros.studies.scenes import fd_corridor
from ped_sim_ros.studies.sets import PARAMETER_SETS, make_params, params_summary
from ped_sim_ros.trajectories.headless import FrameRecorder
from ped_sim_ros.trajectories.pedpy_metrics import fundamental_diagram, pedpy_version
from ped_sim_ros.trajectories.table import Polygon

FD_DENSITIES = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0)


def fd_trajectories(params: SocialForceParams, seed: int, density: float,
                    length: float = 30.0, width: float = 5.0, duration: float = 90.0,
                    sample: float = 1.0):
    """(Simulation, Trajectories): the corridor of ``scenes.fd_corridor`` run for
    ``duration`` s with a frame every ``sample`` s (frame 0 = the start), the
    corridor's rectangle as walkable area."""
    sim = fd_corridor(params, seed, density, length, width)
    k = max(1, int(round(sample / params.dt)))
    rec = FrameRecorder(sim, every=k)
    sim.step(k * int(round(duration / sample)))
    traj = rec.trajectories(area=Polygon.rect(0.0, 0.0, length, width),
                            source=f"fundamental diagram, density {density:g}, seed {seed}")
    return sim, traj


def fd_measure(traj, length: float = 30.0, width: float = 5.0, margin: float = 1.0,
               t_from: float = 30.0, voronoi: bool = True) -> dict:
    """PedPy's measurements in the strip ``margin`` m off each wall (the walls keep
    walkers off them, so the global density understates the crowding) over the frames
    with t >= t_from: classic density (walkers in the strip / its area) and mean speed
    along the corridor (v_i = (x(t + 1 frame) - x(t - 1 frame)) / 2 frames), and with
    ``voronoi`` the Voronoi density and speed; each the mean over frames."""
    res = fundamental_diagram(traj, (0.0, margin, length, width - margin), t_from=t_from,
                              frame_step=1, direction=(1.0, 0.0), voronoi=voronoi)
    out = {"density": res["density_classic"]["mean"], "speed": res["speed_mean"]["mean"],
           "frames": res["frames"]}
    if voronoi:
        out["density_voronoi"] = res["density_voronoi"]["mean"]
        out["speed_voronoi"] = res["speed_voronoi"]["mean"]
    return out


def fd_run(params: SocialForceParams, seed: int, density: float, length: float = 30.0,
           width: float = 5.0, duration: float = 90.0, t_from: float = 30.0,
           margin: float = 1.0, sample: float = 1.0, voronoi: bool = True) -> dict:
    """Unidirectional periodic corridor (``scenes.fd_corridor``) at global density
    ``density``, frames every ``sample`` s, measured with PedPy over [t_from,
    duration] (``fd_measure``); the speed against Weidmann's at the measured classic
    density."""
    sim, traj = fd_trajectories(params, seed, density, length, width, duration, sample)
    m = fd_measure(traj, length, width, margin, t_from, voronoi)
    vw = float(metrics.weidmann_speed(m["density"]))
    return {"seed": seed, "density_nominal": density, "n": int(len(traj.ids)), **m,
            "v0_mean": float(np.mean(sim.state.v0)), "weidmann": vw,
            "rel_err": m["speed"] / vw - 1.0}


def fd_curve(params: SocialForceParams, seeds: int = 2, densities=FD_DENSITIES,
             runs=None, executor: Executor | None = None, voronoi: bool = True) -> list:
    """Seed means per nominal density (from ``runs`` if given, else run them)."""
    if runs is None:
        with opened(executor) as ex:
            runs = ex.calls(fd_run, [{"params": params, "seed": s, "density": r,
                                      "voronoi": voronoi}
                                     for r in densities for s in range(1, seeds + 1)],
                            "fundamental")
    rows = []
    for i, r in enumerate(densities):
        rs = runs[i * seeds:(i + 1) * seeds]
        dm = float(np.mean([x["density"] for x in rs]))
        vm = float(np.mean([x["speed"] for x in rs]))
        vw = float(metrics.weidmann_speed(dm))
        row = {"density_nominal": r, "density": dm, "speed": vm,
               "speed_sd": float(np.std([x["speed"] for x in rs], ddof=1))
               if seeds > 1 else 0.0,
               "weidmann": vw, "rel_err": vm / vw - 1.0}
        if all("density_voronoi" in x for x in rs):
            row["density_voronoi"] = float(np.mean([x["density_voronoi"] for x in rs]))
            row["speed_voronoi"] = float(np.mean([x["speed_voronoi"] for x in rs]))
        rows.append(row)
    return rows


def fd_verdict(rows) -> dict:
    """Speeds decreasing; within FD_MAX_ERR of Weidmann up to 2 /m^2 (issue 14), and the
    looser FD_MAX_ERR_HIGH of the first study above 1.5 /m^2 for comparison."""
    low = [r for r in rows if r["density_nominal"] <= 2.0 + 1e-9]
    high = [r for r in rows if r["density_nominal"] > 1.5 + 1e-9]
    sp = [r["speed"] for r in rows]
    return {"speed decreasing with density": all(a > b for a, b in zip(sp, sp[1:])),
            f"|err| <= {FD_MAX_ERR:.0%} up to 2 /m^2":
                all(abs(r["rel_err"]) <= FD_MAX_ERR for r in low),
            f"|err| <= {FD_MAX_ERR_HIGH:.0%} above 1.5 /m^2":
                all(abs(r["rel_err"]) <= FD_MAX_ERR_HIGH for r in high)}


def exp_fundamental(seeds: int = 4, out: str | None = None, sets=None,
                    executor: Executor | None = None) -> dict:
    """Speed against density in a periodic unidirectional corridor compared with
    Weidmann's curve (v0 = 1.34 m/s, gamma = 1.913 /m^2, rho_max = 5.4 /m^2) for the
    parameter sets (default: ``sets.PARAMETER_SETS``, the package default first)."""
    measured_with = pedpy_version()        # before any run: PedPy is there
    sets = sets or {k: PARAMETER_SETS[k] for k in PARAMETER_SETS}
    jobs = []
    for ov in sets.values():
        p = make_params(ov)
        jobs += [{"params": p, "seed": s, "density": r}
                 for r in FD_DENSITIES for s in range(1, seeds + 1)]
    with opened(executor) as ex:
        runs = ex.calls(fd_run, jobs, "fundamental")
    per = len(FD_DENSITIES) * seeds
    curves = {}
    for i, (name, ov) in enumerate(sets.items()):
        rows = fd_curve(make_params(ov), seeds, FD_DENSITIES, runs[i * per:(i + 1) * per])
        curves[name] = {"params": params_summary(make_params(ov)), "rows": rows,
                        "verdict": fd_verdict(rows)}
    d = {"name": "fundamental", "seeds": seeds, "corridor": "30 x 5 m periodic, "
         "measured 1 m off the walls, 30-90 s", "weidmann": {"v0": 1.34, "gamma": 1.913,
                                                             "rho_max": 5.4},
         "measured_with": measured_with, "curves": curves}
    d["figures"] = _fig_fd(curves, out)
    return d


def _fig_fd(curves, out):
    if not out:
        return []
    fig, ax = new_figure(1, 2, figsize=(9, 3.2))
    rr = np.linspace(0.1, 3.0, 200)
    vw = metrics.weidmann_speed(rr)
    ax[0].plot(rr, vw, "k-", lw=2, label="Weidmann (1993)")
    ax[0].fill_between(rr, vw * (1 - FD_MAX_ERR), vw * (1 + FD_MAX_ERR), color="0.85",
                       label=f"+-{FD_MAX_ERR:.0%}")
    ax[1].plot(rr, rr * vw, "k-", lw=2, label="Weidmann")
    for i, (name, c) in enumerate(curves.items()):
        d = np.array([r["density"] for r in c["rows"]])
        v = np.array([r["speed"] for r in c["rows"]])
        ax[0].plot(d, v, "o-", color=f"C{i}", ms=4, label=f"{name} (classic)")
        ax[1].plot(d, d * v, "o-", color=f"C{i}", ms=4, label=f"{name} (classic)")
        if all("density_voronoi" in r for r in c["rows"]):
            dv = np.array([r["density_voronoi"] for r in c["rows"]])
            vv = np.array([r["speed_voronoi"] for r in c["rows"]])
            ax[0].plot(dv, vv, "s--", color=f"C{i}", ms=4, mfc="none", lw=0.8,
                       label=f"{name} (Voronoi)")
            ax[1].plot(dv, dv * vv, "s--", color=f"C{i}", ms=4, mfc="none", lw=0.8,
                       label=f"{name} (Voronoi)")
    ax[0].set_xlabel("density [1/m^2]")
    ax[0].set_ylabel("speed [m/s]")
    ax[0].set_ylim(0, 1.8)
    ax[0].legend(fontsize=5)
    ax[1].set_xlabel("density [1/m^2]")
    ax[1].set_ylabel("specific flow [1/(m s)]")
    ax[1].legend(fontsize=5)
    ax[0].set_title("measured with PedPy", fontsize=8)
    return [save(fig, out, "fundamental.png")]
