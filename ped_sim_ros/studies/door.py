"""Oscillations of the passing direction at a narrow door ([HMS94] Fig. 3):
``ped-sim experiment door``; clustering of passings by ``metrics.runs_test``."""
from __future__ import annotations

import numpy as np

from ped_sim_ros.core import metrics
from ped_sim_ros.core.params import SocialForceParams
from ped_sim_ros.studies.criteria import DOOR_MAX_Z, DOOR_MIN_PASSINGS, DOOR_MIN_REVERSALS
from ped_sim_ros.studies.executor import Executor, opened
from ped_sim_ros.studies.figures import new_figure, save, snapshot
from ped_sim_ros.studies.scenes import door_data, run_scene, scenario_params
from ped_sim_ros.studies.sets import params_summary, set_name, variants
from ped_sim_ros.studies.stats import spread


def door_run(params: SocialForceParams, seed: int, width: float = 1.0,
             duration: float = 120.0, n_each: int | None = None) -> dict:
    """Two rooms joined by a door at x = 10: the ordered passings (time, +1 = to the
    right / -1 = to the left; each walker's first crossing of the door line) and the
    Wald-Wolfowitz runs test of their signs (metrics.runs_test)."""
    run = run_scene(door_data(width, n_each), params, seed)
    sim = run.sim
    s = sim.state
    xd = 10.0
    side = {int(i): bool(x < xd) for i, x in zip(s.id, s.pos[:, 0])}
    times, signs = [], []
    for _ in range(int(round(duration / sim.params.dt))):
        sim.step()
        left = s.pos[:, 0] < xd
        for i, lft, f in zip(s.id.tolist(), left.tolist(), s.flow.tolist()):
            was = side.get(i)
            if was is not None and was != lft:
                times.append(round(sim.time, 4))
                signs.append(1 if f == 0 else -1)
                side[i] = None
        sim.drain_removed()
    rt = metrics.runs_test(signs)
    rt.update({"seed": seed, "width": width, "times": times, "signs": signs,
               "bursts": _burst_lengths(signs)})
    return rt


def _burst_lengths(signs) -> list:
    out, cur = [], 0
    for k, s in enumerate(signs):
        if k and s != signs[k - 1]:
            out.append(cur)
            cur = 0
        cur += 1
    if cur:
        out.append(cur)
    return out


def exp_door(seeds: int = 4, out: str | None = None, params: SocialForceParams | None = None,
             widths=(0.8, 1.0, 1.2, 1.5, 2.0, 3.0), executor: Executor | None = None) -> dict:
    """Oscillating passing direction at a narrow door ([HMS94] Fig. 3): config/door.yaml
    (1 m door) and the same rooms with wider doors; the control is the wide door, where
    the effect must vanish."""
    p = params or scenario_params("door")
    var = variants(p)
    jobs = [{"params": p, "seed": s, "width": w} for w in widths for s in range(1, seeds + 1)]
    jobs += [{"params": q, "seed": s, "width": w} for q in var.values() for w in (1.0, 3.0)
             for s in range(1, seeds + 1)]
    with opened(executor) as ex:
        res = ex.calls(door_run, jobs, "door")
    vres = res[len(widths) * seeds:]
    res = res[:len(widths) * seeds]
    var_out = {}
    for i, (name, q) in enumerate(var.items()):
        one = vres[(2 * i) * seeds:(2 * i + 1) * seeds]
        three = vres[(2 * i + 1) * seeds:(2 * i + 2) * seeds]
        v = {"params": params_summary(q), "passings": spread([r["n"] for r in one]),
             "reversals": spread([r["reversals"] for r in one]),
             "z": spread([r["z"] for r in one]), "z_3m": spread([r["z"] for r in three])}
        v["verdict"] = {
            f"1 m: passings >= {DOOR_MIN_PASSINGS}": v["passings"]["mean"] >= DOOR_MIN_PASSINGS,
            f"1 m: reversals >= {DOOR_MIN_REVERSALS}":
                v["reversals"]["mean"] >= DOOR_MIN_REVERSALS,
            "1 m: mean z <= -2": v["z"]["mean"] <= DOOR_MAX_Z,
            "3 m: z > -2 (no oscillation)": v["z_3m"]["mean"] > DOOR_MAX_Z}
        var_out[name] = v
    by_w = []
    for i, w in enumerate(widths):
        rs = res[i * seeds:(i + 1) * seeds]
        by_w.append({"width": w, "passings": spread([r["n"] for r in rs]),
                     "reversals": spread([r["reversals"] for r in rs]),
                     "z": spread([r["z"] for r in rs]),
                     "mean_burst": spread([float(np.mean(r["bursts"])) if r["bursts"] else 0
                                           for r in rs]),
                     "per_seed": [{k: r[k] for k in ("seed", "n", "n_pos", "n_neg",
                                                     "reversals", "z")} for r in rs]})
    one = next(b for b in by_w if b["width"] == 1.0)
    wide = by_w[-1]
    verdict = {
        f"1 m: passings >= {DOOR_MIN_PASSINGS}": one["passings"]["mean"] >= DOOR_MIN_PASSINGS,
        f"1 m: reversals >= {DOOR_MIN_REVERSALS}": one["reversals"]["mean"] >= DOOR_MIN_REVERSALS,
        "1 m: mean z <= -2": one["z"]["mean"] <= DOOR_MAX_Z,
        f"{wide['width']:g} m: z > -2 (no oscillation)": wide["z"]["mean"] > DOOR_MAX_Z}
    d = {"name": "door", "params": params_summary(p), "set": set_name(p), "seeds": seeds,
         "variants": var_out,
         "duration_s": 120, "by_width": by_w, "verdict": verdict}
    d["figures"] = _fig_door(res, widths, seeds, by_w, p, out)
    return d


def _fig_door(res, widths, seeds, by_w, p, out):
    if not out:
        return []
    fig, ax = new_figure(1, 2, figsize=(9, 3.2))
    for w, col in ((1.0, "C0"), (widths[-1], "C3")):
        r = res[widths.index(w) * seeds]
        t = np.asarray(r["times"])
        sg = np.asarray(r["signs"])
        ax[0].step(t, np.cumsum(sg > 0), col + "-", where="post", lw=1.2,
                   label=f"{w:g} m door, to the right")
        ax[0].step(t, np.cumsum(sg < 0), col + "--", where="post", lw=1.2,
                   label=f"{w:g} m door, to the left")
    ax[0].set_xlabel("t [s]")
    ax[0].set_ylabel("passings so far")
    ax[0].legend(fontsize=6)
    ax[0].set_title("seed 1: bursts of one direction (1 m) vs simultaneous (wide)",
                    fontsize=8)
    z = [b["z"]["mean"] for b in by_w]
    zlo = [b["z"]["mean"] - b["z"]["min"] for b in by_w]
    zhi = [b["z"]["max"] - b["z"]["mean"] for b in by_w]
    ax[1].errorbar(widths, z, yerr=[zlo, zhi], fmt="o-", capsize=3,
                   label=f"runs-test z (mean, min-max of {seeds} seeds)")
    ax[1].axhline(-2, color="k", ls=":", lw=1, label="z = -2")
    ax[1].set_xlabel("door width [m]")
    ax[1].set_ylabel("z")
    a2 = ax[1].twinx()
    a2.plot(widths, [b["reversals"]["mean"] for b in by_w], "s--", color="C2",
            label="reversals")
    a2.set_ylabel("reversals in 120 s", color="C2")
    ax[1].legend(fontsize=6, loc="lower right")
    ax[1].set_title("clustering vanishes for wide doors", fontsize=8)
    figs = [save(fig, out, "door.png")]
    figs.append(snapshot(door_data(1.0), p, 1, 40.0, out, "door_snapshot.png",
                         "door 1 m, t = 40 s, seed 1", view=(4, 0, 16, 10)))
    return figs
