"""Bottleneck flow: ``ped-sim experiment bottleneck``; the flow of an evacuation through
exits of several widths (``metrics.steady_flow``) against the published specific flow
(about 1.2-2 persons/(m s): Seyfried et al. 2009, Kretz et al. 2006, Liao et al. 2014)
and its linearity in width."""
from __future__ import annotations

import numpy as np

from ped_sim_ros.core import metrics
from ped_sim_ros.core.params import SocialForceParams
from ped_sim_ros.studies.criteria import BN_RANGE
from ped_sim_ros.studies.executor import Executor, opened
from ped_sim_ros.studies.figures import new_figure, save
from ped_sim_ros.studies.scenes import bottleneck_data, run_scene
from ped_sim_ros.studies.sets import PARAMETER_SETS, make_params, params_summary
from ped_sim_ros.studies.stats import spread

BN_WIDTHS = (0.8, 1.0, 1.2, 1.6, 2.0, 2.5)


def bottleneck_run(params: SocialForceParams, seed: int, width: float, n: int = 150,
                   duration: float = 120.0, corridor: float = 2.0) -> dict:
    """Evacuation of ``n`` walkers through an exit of ``width`` m: passing times at the
    corridor's end and the steady flow J (metrics.steady_flow: from the 10 % to the 80 %
    passing, start-up and stragglers excluded; NaN if fewer passed = clogged)."""
    run = run_scene(bottleneck_data(width, n, corridor=corridor), params, seed)
    sim = run.sim
    s = sim.state
    x_line = 10.0 + corridor
    past = {int(i): False for i in s.id}
    times = []
    for _ in range(int(round(duration / sim.params.dt))):
        sim.step()
        for i, x in zip(s.id.tolist(), s.pos[:, 0].tolist()):
            if not past.get(i, True) and x >= x_line:
                past[i] = True
                times.append(round(sim.time, 4))
        sim.drain_removed()
        if len(times) >= n or s.n == 0:
            break
    return {"seed": seed, "width": width, "n": n, "passed": len(times), "times": times,
            "flow": metrics.steady_flow(times, n)}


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
        rows.append({"width": w, "flow": J, "specific": (J["mean"] / w)
                     if J["mean"] is not None else None,
                     "passed": [r["passed"] for r in rs],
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
         "reference_range": list(BN_RANGE), "curves": curves}
    d["figures"] = _fig_bn(curves, out)
    return d


def _fig_bn(curves, out):
    if not out:
        return []
    fig, ax = new_figure(1, 2, figsize=(9, 3.2))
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
    return [save(fig, out, "bottleneck.png")]
