"""The search for one default parameter set (issue 14): ``python -m
ped_sim_ros.studies.default_search``.

Every candidate set is judged on every phenomenon by the experiments' own runs (one
seeded, single-threaded run per job of the executor), against the criteria of
``studies.criteria`` with the issue's tighter Weidmann bound:

* lanes (Fig. 2): band index Y and Rex-Loewen Phi over 60-180 s (``lanes_run``);
* door (Fig. 3): the 1 m door oscillates (passings, reversals, runs-test z <= -2), the
  3 m door does not (z > -2) (``door_run``);
* roundabouts (Fig. 4): correlation time of Omega over the dwell time (``crossing_run``);
* Weidmann: speed within 20 % of Weidmann's at 0.5, 1, 1.5 and 2 /m^2 (``fd_run``);
* bottleneck: J/b in [1.2, 2.0] /(m s) at 1.2 and 2.0 m, J linear in b over 1, 1.2 and
  2 m (R^2 >= 0.95), and a 1 m exit that does not clog (``bottleneck_run``);
* head-on: two walkers meeting exactly head-on pass within 10 s (``head_on_run``);
* walls: no walker ever on the wrong side of a wall in the door scene (``walls_run``).

The search is staged so that it fits two shared cores: a coarse screen (1 seed, the
crossing shortened to 400 s) over a grid of the dimensions that decide the phenomena
(step time, ellipse axis, fluctuations) at two repulsion settings, a refinement round
that varies the other parameters one at a time around the best screened points, and a
confirmation of the best few with more seeds and the full-length crossing.
"""
from __future__ import annotations

import argparse
import itertools
import json
import math
import time

import numpy as np

from ped_sim_ros.core import metrics
from ped_sim_ros.core.params import SocialForceParams
from ped_sim_ros.core.sim import Simulation
from ped_sim_ros.studies.bottleneck import bottleneck_run
from ped_sim_ros.studies.criteria import (BN_RANGE, DOOR_MAX_Z, DOOR_MIN_PASSINGS,
                                          DOOR_MIN_REVERSALS, FD_MAX_ERR, LANES_MIN_PHI,
                                          LANES_MIN_Y, ROUND_MIN_RATIO)
from ped_sim_ros.studies.crossing import crossing_run
from ped_sim_ros.studies.door import door_run
from ped_sim_ros.studies.executor import Executor, opened
from ped_sim_ros.studies.fundamental import fd_run
from ped_sim_ros.studies.lanes import lanes_run
from ped_sim_ros.studies.scenes import door_data, run_scene

#: Densities of the fundamental diagram (the issue: within 20 % up to 2 /m^2).
FD_CHECK = (0.5, 1.0, 1.5, 2.0)
#: Exit widths: 1 m must not clog; 1.2 and 2 m must give J/b in range; all three a line.
BN_CHECK = (1.0, 1.2, 2.0)
#: Head-on pair: passing later than this counts as a deadlock [P]: without interaction
#: they are 1 m past each other after 4.1 s; the measured dodges take 0.1-0.4 s more.
HEAD_ON_MAX_S = 10.0
#: R^2 of J(b) for "linear in width" (the bottleneck experiment's criterion).
BN_MIN_R2 = 0.95
PHENOMENA = ("lanes", "door", "roundabout", "weidmann", "bottleneck", "head_on", "walls")


# --------------------------------------------------------------------------- runs
def head_on_run(params: SocialForceParams, seed: int, T: float = 20.0) -> dict:
    """Two walkers 10 m apart on one line walking at each other at 1.34 m/s: the time at
    which the east walker is 1 m past the west walker (None: not within T) and their
    closest centre distance."""
    sim = Simulation((-20, -10, 20, 10), params=params, seed=seed, parallel=False)
    de = sim.add_route([sim.add_destination(direction=(1, 0))])
    dw = sim.add_route([sim.add_destination(direction=(-1, 0))])
    sim.add_walkers([[-5.0, 0.0]], de, v0=1.34, vel=[[1.34, 0.0]])
    sim.add_walkers([[5.0, 0.0]], dw, v0=1.34, vel=[[-1.34, 0.0]])
    closest = math.inf
    for _ in range(int(round(T / params.dt))):
        sim.step(1)
        x = sim.state.pos
        closest = min(closest, float(np.hypot(*(x[0] - x[1]))))
        if x[0, 0] > x[1, 0] + 1.0:
            return {"seed": seed, "passed_s": round(sim.time, 3), "closest": closest}
    return {"seed": seed, "passed_s": None, "closest": closest}


def walls_run(params: SocialForceParams, seed: int, duration: float = 120.0,
              width: float = 1.0) -> dict:
    """The door scene (two 10 x 10 m rooms, 50 + 50 walkers): after every step, every
    walker inside the rooms' outline, and every change of side of the partition at
    x = 10 through the door (the crossing point's y within the opening). Counts the
    walkers that broke either, and the steps the integrator's guard cancelled."""
    run = run_scene(door_data(width), params, seed)
    sim = run.sim
    s = sim.state
    lo, hi = 5.0 - width / 2, 5.0 + width / 2
    prev = {int(i): (float(x), float(y)) for i, x, y in zip(s.id, s.pos[:, 0], s.pos[:, 1])}
    outside = through = 0
    for _ in range(int(round(duration / sim.params.dt))):
        sim.step()
        for i, x, y in zip(s.id.tolist(), s.pos[:, 0].tolist(), s.pos[:, 1].tolist()):
            if not (0.0 < x < 20.0 and 0.0 < y < 10.0):
                outside += 1
            p = prev.get(i)
            if p is not None and (p[0] - 10.0) * (x - 10.0) < 0.0:
                t = (10.0 - p[0]) / (x - p[0])
                yc = p[1] + t * (y - p[1])
                if not (lo < yc < hi):
                    through += 1
            prev[i] = (x, y)
        sim.drain_removed()
    return {"seed": seed, "outside": outside, "through_wall": through,
            "guarded_steps": int(sim.blocked_steps)}


# --------------------------------------------------------------------------- judge
def _jobs(p: SocialForceParams, seeds, crossing_s: float) -> list:
    """(function, kwargs) of every run that judges ``p``."""
    out = []
    for s in seeds:
        out.append((lanes_run, {"params": p, "seed": s}))
        out.append((door_run, {"params": p, "seed": s, "width": 1.0}))
        out.append((door_run, {"params": p, "seed": s, "width": 3.0}))
        out.append((crossing_run, {"params": p, "seed": s, "duration": crossing_s}))
        # classic density and mean speed (PedPy) judge a set; the Voronoi cells are left out
        out += [(fd_run, {"params": p, "seed": s, "density": r, "voronoi": False})
                for r in FD_CHECK]
        out += [(bottleneck_run, {"params": p, "seed": s, "width": w}) for w in BN_CHECK]
        out.append((head_on_run, {"params": p, "seed": s}))
        out.append((walls_run, {"params": p, "seed": s}))
    return out


def run_job(job) -> dict:
    """One run (a picklable (name, kwargs) pair for the executor)."""
    name, kw = job
    fn = {f.__name__: f for f in (lanes_run, door_run, crossing_run, fd_run,
                                  bottleneck_run, head_on_run, walls_run)}[name]
    p = kw["params"]
    kw = {**kw, "params": SocialForceParams(**p)}
    r = fn(**kw)
    # the bulky per-sample series are not needed here
    for k in ("t", "Y", "Phi", "v_along", "times", "signs", "bursts", "Omega", "count",
              "n_total", "chi_ew", "chi_ns", "n_t"):
        r.pop(k, None)
    return {"fn": name, **{k: v for k, v in kw.items() if k != "params"}, **r}


def verdict(runs: list) -> dict:
    """The measures of one parameter set from its runs and the pass/fail per phenomenon."""
    by = {}
    for r in runs:
        by.setdefault(r["fn"], []).append(r)
    la = by["lanes_run"]
    Y = float(np.mean([r["Y_mean"] for r in la]))
    Phi = float(np.mean([r["Phi_mean"] for r in la]))
    d1 = [r for r in by["door_run"] if r["width"] == 1.0]
    d3 = [r for r in by["door_run"] if r["width"] == 3.0]
    door = {"passings_1m": float(np.mean([r["n"] for r in d1])),
            "reversals_1m": float(np.mean([r["reversals"] for r in d1])),
            "z_1m": float(np.mean([r["z"] for r in d1])),
            "z_3m": float(np.mean([r["z"] for r in d3]))}
    ratio = float(np.mean([r["ratio"] for r in by["crossing_run"]]))
    fd = {}
    for r in by["fd_run"]:
        fd.setdefault(r["density_nominal"], []).append(r)
    fd_rows = []
    for rho in FD_CHECK:
        rs = fd[rho]
        dm = float(np.mean([x["density"] for x in rs]))
        vm = float(np.mean([x["speed"] for x in rs]))
        fd_rows.append({"density": dm, "speed": vm,
                        "rel_err": vm / float(metrics.weidmann_speed(dm)) - 1.0})
    bn = {}
    for r in by["bottleneck_run"]:
        bn.setdefault(r["width"], []).append(r)
    flows = {w: [x["flow"] for x in bn[w]] for w in BN_CHECK}
    clog = {w: sum(1 for f in v if not np.isfinite(f)) for w, v in flows.items()}
    Jm = {w: float(np.mean(v)) if all(np.isfinite(v)) else float("nan")
          for w, v in flows.items()}
    fit = metrics.linear_fit(list(BN_CHECK), [Jm[w] for w in BN_CHECK]) \
        if all(np.isfinite(list(Jm.values()))) else {"r2": float("nan")}
    spec = {w: Jm[w] / w for w in BN_CHECK}
    ho = by["head_on_run"]
    wa = by["walls_run"]
    m = {"Y": Y, "Phi": Phi, **door, "crossing_ratio": ratio,
         "fd_rel_err": [r["rel_err"] for r in fd_rows],
         "fd_speed": [r["speed"] for r in fd_rows],
         "bn_specific": {str(w): spec[w] for w in BN_CHECK},
         "bn_r2": float(fit["r2"]), "bn_clogged_seeds": {str(w): c for w, c in clog.items()},
         "head_on_passed_s": [r["passed_s"] for r in ho],
         "head_on_closest": [r["closest"] for r in ho],
         "wall_violations": int(sum(r["outside"] + r["through_wall"] for r in wa)),
         "guarded_steps": int(sum(r["guarded_steps"] for r in wa))}
    ok = {"lanes": Y >= LANES_MIN_Y and Phi >= LANES_MIN_PHI,
          "door": door["passings_1m"] >= DOOR_MIN_PASSINGS and
          door["reversals_1m"] >= DOOR_MIN_REVERSALS and door["z_1m"] <= DOOR_MAX_Z and
          door["z_3m"] > DOOR_MAX_Z,
          "roundabout": ratio >= ROUND_MIN_RATIO,
          "weidmann": all(abs(e) <= FD_MAX_ERR for e in m["fd_rel_err"]),
          "bottleneck": all(np.isfinite(spec[w]) and BN_RANGE[0] <= spec[w] <= BN_RANGE[1]
                            for w in (1.2, 2.0)) and clog[1.0] == 0 and
          np.isfinite(fit["r2"]) and fit["r2"] >= BN_MIN_R2,
          "head_on": all(t is not None and t <= HEAD_ON_MAX_S for t in m["head_on_passed_s"]),
          "walls": m["wall_violations"] == 0}
    return {"measures": m, "ok": ok, "score": int(sum(ok.values()))}


def judge_many(sets: list, seeds=(1,), crossing_s: float = 400.0,
               executor: Executor | None = None, label: str = "search") -> list:
    """``verdict`` of every parameter set (a list of override dicts), all runs of all
    sets handed to the executor at once (results in submission order)."""
    jobs, owner = [], []
    for k, ov in enumerate(sets):
        p = SocialForceParams().replace(**ov)
        for fn, kw in _jobs(p, seeds, crossing_s):
            jobs.append((fn.__name__, {**kw, "params": p.as_dict()}))
            owner.append(k)
    with opened(executor) as ex:
        res = ex.map(run_job, jobs, label)
    out = []
    for k, ov in enumerate(sets):
        runs = [r for r, o in zip(res, owner) if o == k]
        v = verdict(runs)
        out.append({"overrides": ov, "seeds": list(seeds), "crossing_s": crossing_s, **v})
    return out


# --------------------------------------------------------------------------- stages
#: Base of the screen: the [HM95] values (the published numbers) ...
HM95_BASE = {"tau": 0.5, "V0": 2.1, "sigma": 0.3, "U0": 10.0, "R": 0.2, "c": 0.5}
#: ... and the repulsion of the first study's calibrated set.
CAL_BASE = {**HM95_BASE, "V0": 2.5, "c": 0.3, "R": 0.1}
SCREEN_STEP = (0.4, 0.6, 0.8, 1.2, 2.0)
SCREEN_AXIS = ("velocity", "desired")
SCREEN_NOISE = (0.0, 0.1, 0.3)


def screen_sets() -> list:
    """Stage 1: step time x ellipse axis x fluctuations at two repulsion settings
    (5 x 2 x 3 x 2 = 60 sets)."""
    out = []
    for base, st, ax, nz in itertools.product((HM95_BASE, CAL_BASE), SCREEN_STEP,
                                              SCREEN_AXIS, SCREEN_NOISE):
        out.append({**base, "step_time": st, "ellipse_axis": ax, "noise": nz})
    return out


#: Stage 2: one parameter at a time around a screened set (step time by the signed
#: offsets), and the repulsion's range and strength together (the screen shows the
#: conflict: short ellipses give roundabouts but too fast dense crowds; a longer or
#: stronger repulsion slows dense crowds down).
REFINE = {"V0": (3.0, 3.5, 4.5), "sigma": (0.35, 0.4, 0.5), "c": (0.2, 0.5),
          "R": (0.15, 0.2), "tau": (0.7, 1.0), "noise": (0.05, 0.2),
          "step_time": (-0.2, 0.2)}
REFINE_PAIRS = [{"V0": v, "sigma": sg} for v in (3.0, 4.0) for sg in (0.4, 0.5)]


def refine_sets(best: list, done: list) -> list:
    """Neighbours of the given sets (one parameter changed, or a REFINE_PAIRS pair),
    without the ones already judged."""
    seen = {json.dumps(d, sort_keys=True) for d in done}
    out = []

    def add(new):
        key = json.dumps(new, sort_keys=True)
        if key not in seen:
            seen.add(key)
            out.append(new)
    for ov in best:
        for k, vals in REFINE.items():
            for v in vals:
                new = dict(ov)
                new[k] = round(ov[k] + v, 6) if k == "step_time" else v
                if k == "step_time" and new[k] <= 0:
                    continue
                add(new)
        for pair in REFINE_PAIRS:
            add({**ov, **pair})
    return out


def _rank(card) -> tuple:
    """Score first, then how close the failing criteria came (sum of normalised
    margins: larger is better)."""
    m = card["measures"]
    margin = (min(m["Y"] - LANES_MIN_Y, m["Phi"] - LANES_MIN_PHI) +
              min(DOOR_MAX_Z - m["z_1m"], m["z_3m"] - DOOR_MAX_Z) / 4 +
              (m["crossing_ratio"] - ROUND_MIN_RATIO) +
              (FD_MAX_ERR - max(abs(e) for e in m["fd_rel_err"])))
    return (card["score"], margin)


def margins(card) -> dict:
    """How far each criterion is from its threshold, relative to the threshold's scale
    (> 0: passed with room; the weakest passed criterion decides between sets with the
    same score, ``_robust``)."""
    m = card["measures"]
    spec = [m["bn_specific"][k] for k in ("1.2", "2.0")]     # the widths of the range check
    lo, hi = BN_RANGE
    return {"lanes": min((m["Y"] - LANES_MIN_Y) / LANES_MIN_Y,
                         (m["Phi"] - LANES_MIN_PHI) / LANES_MIN_PHI),
            "door": min((DOOR_MAX_Z - m["z_1m"]) / 2, (m["z_3m"] - DOOR_MAX_Z) / 2,
                        (m["passings_1m"] - DOOR_MIN_PASSINGS) / DOOR_MIN_PASSINGS,
                        (m["reversals_1m"] - DOOR_MIN_REVERSALS) / DOOR_MIN_REVERSALS),
            "roundabout": (m["crossing_ratio"] - ROUND_MIN_RATIO) / ROUND_MIN_RATIO,
            "weidmann": (FD_MAX_ERR - max(abs(e) for e in m["fd_rel_err"])) / FD_MAX_ERR,
            "bottleneck": min([min(v - lo, hi - v) / (hi - lo) if math.isfinite(v) else -1.0
                               for v in spec] +
                              [(m["bn_r2"] - BN_MIN_R2) / (1 - BN_MIN_R2)
                               if math.isfinite(m["bn_r2"]) else -1.0])}


def _robust(card) -> tuple:
    """The choice among confirmed sets: most criteria met, then the largest margin of
    the weakest criterion met (the set least likely to lose one on other seeds)."""
    mg = margins(card)
    met = [mg[k] for k in mg if card["ok"][k]]
    return (card["score"], min(met) if met else -1.0)


def _compact(card) -> dict:
    m = card["measures"]
    return {"overrides": card["overrides"], "score": card["score"], "ok": card["ok"],
            "seeds": card["seeds"], "crossing_s": card["crossing_s"],
            "measures": {k: m[k] for k in ("Y", "Phi", "passings_1m", "reversals_1m",
                                           "z_1m", "z_3m", "crossing_ratio", "fd_rel_err",
                                           "bn_specific", "bn_r2", "head_on_passed_s",
                                           "wall_violations")}}


def summarise(stages: list) -> dict:
    """One file for the results page: per stage (in order) how many sets with how many
    seeds, its wall time and its cards (compact); the chosen default = the best card of
    the last stage."""
    out = {"stages": [], "n_sets": 0}
    for st in stages:
        out["stages"].append({"stage": st["stage"], "n_sets": st["n_sets"],
                              "seeds": st["seeds"], "crossing_s": st["crossing_s"],
                              "wall_s": st["wall_s"],
                              "cards": [_compact(c) for c in st["cards"]]})
        out["n_sets"] += st["n_sets"]
    last = sorted(stages[-1]["cards"], key=_robust, reverse=True)
    out["stages"][-1]["cards"] = [_compact(c) for c in last]
    for c, full in zip(out["stages"][-1]["cards"], last):
        c["margins"] = margins(full)
    out["chosen"] = {**_compact(last[0]), "margins": margins(last[0])}
    out["choice"] = ("most criteria met, then the largest relative margin of the weakest "
                     "criterion met (default_search._robust)")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ped_sim_ros.studies.default_search",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("stage", choices=("screen", "refine", "confirm", "summary"))
    ap.add_argument("--out", required=True, help="JSON file of this stage's cards")
    ap.add_argument("--from", dest="prev", action="append", default=[],
                    help="JSON of earlier stages (refine: neighbours of their best; "
                         "confirm: their best)")
    ap.add_argument("--best", type=int, default=4, help="how many sets to carry on")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--crossing-s", type=float, default=400.0)
    ap.add_argument("--sets", default=None, help="JSON list of override dicts (refine: "
                    "the sets to vary around; confirm: the sets to confirm)")
    a = ap.parse_args(argv)
    prev, stages = [], []
    for f in a.prev:
        with open(f, encoding="utf-8") as fh:
            stages.append(json.load(fh))
            prev += stages[-1]["cards"]
    if a.stage == "summary":
        with open(a.out, "w", encoding="utf-8") as fh:
            json.dump(summarise(stages), fh, indent=1, default=float)
        return 0
    prev.sort(key=_rank, reverse=True)
    if a.stage == "screen":
        sets = screen_sets()
    elif a.stage == "refine":
        around = json.loads(a.sets) if a.sets else [c["overrides"] for c in prev[:a.best]]
        sets = refine_sets(around, [c["overrides"] for c in prev])
    else:
        sets = json.loads(a.sets) if a.sets else [c["overrides"] for c in prev[:a.best]]
    t0 = time.perf_counter()
    cards = judge_many(sets, tuple(range(1, a.seeds + 1)), a.crossing_s, label=a.stage)
    cards.sort(key=_rank, reverse=True)
    with open(a.out, "w", encoding="utf-8") as fh:
        json.dump({"stage": a.stage, "seeds": a.seeds, "crossing_s": a.crossing_s,
                   "n_sets": len(sets), "wall_s": round(time.perf_counter() - t0, 1),
                   "cards": cards}, fh, indent=1, default=float)
    for c in cards[:10]:
        print(c["score"], {k: int(v) for k, v in c["ok"].items()}, c["overrides"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
