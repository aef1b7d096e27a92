"""Bottleneck flow: ``ped-sim experiment bottleneck``; the flow of an evacuation through
exits of several widths against the published specific flow (about 1.2-2 persons/(m s):
Seyfried et al. 2009, Kretz et al. 2006, Liao et al. 2014) and its linearity in width.
Measured with PedPy (the optional extra ``analysis``; trajectories/pedpy_metrics.py) at
a line across the corridor's end: the N-t curve and crossing times (``compute_n_t``),
the steady flow J from the 10 % to the 80 % passing (``metrics.steady_flow`` on those
crossings) and beside it PedPy's ``compute_flow`` over the same passings."""
from __future__ import annotations

import numpy as np
from matplotlib import colormaps

from ped_sim_ros.core import metrics
from ped_sim_ros.core.params import SocialForceParams
from ped_sim_ros.studies.criteria import BN_RANGE
from ped_sim_ros.studies.executor import Executor, opened
from ped_sim_ros.studies.figures import new_figure, save
from ped_sim_ros.studies.scenes import bottleneck_data, run_scene
from ped_sim_ros.studies.sets import PARAMETER_SETS, make_params, params_summary
from ped_sim_ros.studies.stats import spread
from ped_sim_ros.trajectories.headless import FrameRecorder
from ped_sim_ros.trajectories.pedpy_metrics import bottleneck_flow, pedpy_version

BN_WIDTHS = (0.8, 1.0, 1.2, 1.6, 2.0, 2.5)
#: Windows of PedPy's compute_flow, s: 5-20 windows over the steady phase of the
#: widths here (27-90 s), 6-20 passings each.
BN_WINDOW = 5.0


def bottleneck_run(params: SocialForceParams, seed: int, width: float, n: int = 150,
                   duration: float = 120.0, corridor: float = 2.0, every: int = 1) -> dict:
    """Evacuation of ``n`` walkers through an exit of ``width`` m (``scenes.
    bottleneck_data``), a frame every ``every`` steps until the room is empty or
    ``duration`` s (passings up to ``duration`` count), measured with PedPy
    (``bottleneck_measure``)."""
    run = run_scene(bottleneck_data(width, n, corridor=corridor), params, seed)
    sim = run.sim
    rec = FrameRecorder(sim, every=every)
    for _ in range(int(round(duration / sim.params.dt))):
        sim.step()
        sim.drain_removed()
        if sim.state.n == 0:          # everyone left through the goal past the line
            break
    else:
        # PedPy counts a crossing only with a frame after it: one more frame, so that
        # a walker crossing in the run's last step (at ``duration``) is counted
        sim.step(every)
    traj = rec.trajectories(world=run.scenario.world,
                            source=f"bottleneck {width:g} m, seed {seed}")
    return {"seed": seed, "width": width, "n": n, **bottleneck_measure(traj, n, corridor)}


def bottleneck_measure(traj, n: int, corridor: float = 2.0, room: float = 10.0) -> dict:
    """PedPy at the line x = room + corridor across the world (the corridor's end):
    passings, their times, the steady flow ``flow`` (metrics.steady_flow: from the 10 %
    to the 80 % passing, start-up and stragglers excluded; NaN if fewer passed =
    clogged), PedPy's mean flow over the same passings ``flow_pedpy`` (windows of
    BN_WINDOW s), the N-t curve at its steps and the walkers PedPy's N-t missed
    (``pedpy_metrics.missed_crossings``)."""
    x = float(room + corridor)
    res = bottleneck_flow(traj, [[x, 0.0], [x, float(room)]], n=n, window=BN_WINDOW)
    return {"passed": res["passed"], "times": res["times"], "flow": res["flow"],
            "flow_pedpy": res["flow_pedpy"], "windows": len(res["phase_windows"]),
            "n_t": res["n_t"], "missed_crossings": res["missed_crossings"]}


def bottleneck_curve(params, seeds=3, widths=BN_WIDTHS, runs=None,
                     executor: Executor | None = None) -> dict:
    """Flow per width (seed means), its line J(b), the offset b0 and the verdict (from
    ``runs`` if given, else run them)."""
    if runs is None:
        with opened(executor) as ex:
            runs = ex.calls(bottleneck_run, [{"params": params, "seed": s, "width": w}
                                             for w in widths for s in range(1, seeds + 1)],
                            "bottleneck")
    rows = []
    for i, w in enumerate(widths):
        rs = runs[i * seeds:(i + 1) * seeds]
        J = spread([r["flow"] for r in rs])
        both = [r for r in rs if np.isfinite(r["flow"]) and np.isfinite(r["flow_pedpy"])]
        rows.append({"width": w, "flow": J, "specific": (J["mean"] / w)
                     if J["mean"] is not None else None,
                     "flow_pedpy": spread([r["flow_pedpy"] for r in both]),
                     "pedpy_rel": spread([r["flow_pedpy"] / r["flow"] - 1 for r in both]),
                     "passed": [r["passed"] for r in rs],
                     "missed_crossings": sum(r["missed_crossings"] for r in rs),
                     "clogged_seeds": sum(1 for r in rs if not np.isfinite(r["flow"]))})
    ok = [r for r in rows if r["flow"]["mean"] is not None and r["clogged_seeds"] == 0]
    fit = metrics.linear_fit([r["width"] for r in ok], [r["flow"]["mean"] for r in ok])
    b0 = -fit["intercept"] / fit["slope"] if fit["slope"] and np.isfinite(fit["slope"]) \
        else None
    spec = {r["width"]: r["specific"] for r in rows}
    verdict = {f"J/b in [{BN_RANGE[0]}, {BN_RANGE[1]}] at {w:g} m":
               (spec.get(w) is not None and BN_RANGE[0] <= spec[w] <= BN_RANGE[1])
               for w in (1.2, 2.0)}
    verdict["linear in width (R^2 >= 0.95)"] = bool(np.isfinite(fit["r2"]) and
                                                   fit["r2"] >= 0.95)
    return {"rows": rows, "fit": fit, "b0": b0, "verdict": verdict}


def exp_bottleneck(seeds: int = 3, out: str | None = None, sets=None,
                   executor: Executor | None = None) -> dict:
    """Flow of 150 walkers out of a 10 x 10 m room through exits of several widths,
    per metre of width against the published range and linearity in width."""
    measured_with = pedpy_version()        # before any run: PedPy is there
    sets = sets or {k: PARAMETER_SETS[k] for k in PARAMETER_SETS}
    jobs = []
    for ov in sets.values():
        jobs += [{"params": make_params(ov), "seed": s, "width": w}
                 for w in BN_WIDTHS for s in range(1, seeds + 1)]
    with opened(executor) as ex:
        runs = ex.calls(bottleneck_run, jobs, "bottleneck")
    per = len(BN_WIDTHS) * seeds
    curves = {}
    for i, (name, ov) in enumerate(sets.items()):
        c = bottleneck_curve(make_params(ov), seeds, BN_WIDTHS, runs[i * per:(i + 1) * per])
        c["params"] = params_summary(make_params(ov))
        curves[name] = c
    d = {"name": "bottleneck", "seeds": seeds, "walkers": 150,
         "geometry": "10 x 10 m room, exit corridor 2 m long, flow at its end",
         "reference_range": list(BN_RANGE), "measured_with": measured_with,
         "window_s": BN_WINDOW, "curves": curves}
    first = list(curves)[0]
    d["figures"] = _fig_bn(curves, out, first, [r for r in runs[:per] if r["seed"] == 1])
    return d


def _fig_bn(curves, out, first=None, nt_runs=()):
    """J(b) and J/b per set, and PedPy's N-t curves of ``nt_runs`` (seed 1 of the set
    ``first`` at each width)."""
    if not out:
        return []
    fig, ax = new_figure(1, 3, figsize=(13, 3.2))
    bb = np.linspace(0, 2.7, 10)
    ax[0].fill_between(bb, BN_RANGE[0] * bb, BN_RANGE[1] * bb, color="0.85",
                       label="1.2-2.0 b (published)")
    ax[1].axhspan(*BN_RANGE, color="0.85", label="published range")
    for i, (name, c) in enumerate(curves.items()):
        w = np.array([r["width"] for r in c["rows"]])
        J = np.array([np.nan if r["flow"]["mean"] is None else r["flow"]["mean"]
                      for r in c["rows"]])
        ax[0].plot(w, J, "o", color=f"C{i}", label=name)
        f = c["fit"]
        if np.isfinite(f["slope"]):
            ax[0].plot(bb, f["slope"] * bb + f["intercept"], "-", color=f"C{i}", lw=0.8)
        ax[1].plot(w, J / w, "o-", color=f"C{i}", label=name)
    ax[0].set_xlabel("exit width b [m]")
    ax[0].set_ylabel("flow J [1/s]")
    ax[0].set_ylim(0, None)
    ax[0].legend(fontsize=6)
    ax[1].set_xlabel("exit width b [m]")
    ax[1].set_ylabel("J / b [1/(m s)]")
    ax[1].legend(fontsize=6)
    for k, r in enumerate(nt_runs):
        t, c = r["n_t"]["time"], r["n_t"]["count"]
        ax[2].step([0.0] + list(t), [0] + list(c), where="post", lw=1,
                   color=colormaps["viridis"](k / max(1, len(nt_runs) - 1)),
                   label=f"b = {r['width']:g} m")
    ax[2].set_xlabel("t [s]")
    ax[2].set_ylabel("N passed")
    ax[2].set_title(f"N-t at the corridor end (PedPy), {first}, seed 1", fontsize=8)
    ax[2].legend(fontsize=6)
    return [save(fig, out, "bottleneck.png")]
