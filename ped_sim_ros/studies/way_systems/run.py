"""One way-system run on the core and its measurements: ``run_trail_scenario``,
``trail_metrics``."""
from __future__ import annotations

import dataclasses
import math
import os

from ped_sim_ros.core.scenario_run import ScenarioRun
from ped_sim_ros.core.trail import TrailField
from ped_sim_ros.scenario import load_scenario
from ped_sim_ros.studies.figures import draw_trail_picture
from ped_sim_ros.studies.progress import Progress
from ped_sim_ros.studies.way_systems.depth import THRESHOLD_FRACTION, pair_depth
from ped_sim_ros.studies.way_systems.network import CLIP_RADIUS, network_length, references
from ped_sim_ros.studies.way_systems.recorder import TrailRecorder
from ped_sim_ros.studies.way_systems.scenarios import way_geometry

def _as_scenario(scenario_or_path):
    if isinstance(scenario_or_path, (str, bytes, os.PathLike)):
        return load_scenario(scenario_or_path)
    return scenario_or_path


def _with_trail(scenario, **changes):
    """A copy of the scenario with trail parameters changed (e.g. q for a sweep)."""
    return dataclasses.replace(scenario, trail=scenario.trail.replace(**changes))


class TrailRun:
    """A way-system run: ``run`` (core ScenarioRun), ``trail`` (TrailField),
    ``recorder`` (TrailRecorder), ``scenario``, ``geometry`` (entries...)."""

    def __init__(self, scenario, seed=None, parallel: bool = True):
        self.scenario = scenario
        self.geometry = way_geometry(scenario)
        self.run = ScenarioRun(scenario, seed=seed, parallel=parallel)
        self.sim = self.run.sim
        self.trail = TrailField.for_sim(self.sim, scenario.trail)
        self.recorder = None
        self.collapsed_at = None
        if self.geometry is not None:
            dur = scenario.duration
            avg = min(dur / 3.0, scenario.trail.T)   # network measured on the last T
            self.threshold = THRESHOLD_FRACTION * pair_depth(scenario)
            self.recorder = TrailRecorder(self.trail, self.geometry["entries"],
                                          self.threshold, CLIP_RADIUS,
                                          average_from=dur - avg).attach(self.sim)

    def expected_walkers(self) -> float:
        """Walkers present in free flow: sum over flows of rate x distance / speed."""
        sc = self.scenario
        v = sc.social_force.speed_mean
        total = 0.0
        for f in sc.flows:
            if f.goals:
                g = f.goals[0].coords
                d = math.hypot(g[0] - f.source.coords[0], g[1] - f.source.coords[1])
                total += f.rate * d / v
        return total

    def advance(self, seconds: float, progress=None) -> "TrailRun":
        """Run on; stops early (``collapsed_at`` set) when walkers pile up: more than
        ``COLLAPSE_FACTOR`` times the free-flow number are in the world, i.e. the trails
        hold them (the paper's "q too large")."""
        t_end = self.sim.time + seconds
        limit = COLLAPSE_FACTOR * self.expected_walkers() + 10
        while self.sim.time < t_end - 1e-9 and self.collapsed_at is None:
            self.run.advance(min(10.0, t_end - self.sim.time))
            if self.sim.state.n > limit:
                self.collapsed_at = self.sim.time
            if progress:
                progress(self.sim.time)
        return self


#: A run has collapsed when this many times the free-flow number of walkers are in the
#: world [P]: Poisson fluctuations of the free flow stay below 2x (pilot runs); a
#: collapse piles up 10x and more within a few T.
COLLAPSE_FACTOR = 3.0


def run_trail_scenario(scenario, duration: float | None = None, seed: int | None = None,
                       picture: str | None = None, progress: bool = False,
                       **trail_changes) -> dict:
    """Run a trail scenario (path or ``Scenario``) headless; ``trail_changes`` override
    TrailParams (e.g. q=0.1). Returns ``trail_metrics`` plus the run itself (key
    ``run``: a ``TrailRun``)."""
    sc = _as_scenario(scenario)
    if trail_changes:
        sc = _with_trail(sc, **trail_changes)
    if duration is not None:
        sc = dataclasses.replace(sc, duration=float(duration))
    tr = TrailRun(sc, seed=seed)
    bar = Progress(sc.duration, sc.name) if progress else None
    tr.advance(sc.duration, (lambda t: bar.update(t, f"{tr.sim.state.n} walkers"))
               if bar else None)
    if bar:
        bar.close()
    out = trail_metrics(tr)
    if picture:
        entries = tr.geometry["entries"] if tr.geometry else None
        draw_trail_picture(tr.sim, tr.trail, picture, entries=entries)
        out["picture"] = picture
    out["run"] = tr
    return out


def trail_metrics(run, sim=None, trail=None) -> dict:
    """Measurements of a trail run, JSON-ready.

    ``trail_metrics(trail_run)`` for a ``TrailRun``; ``trail_metrics(scenario, sim,
    trail)`` for any run (the CLI's): the network length needs a way-system scenario
    (``metrics.way_system``), the rest works for any scenario.
    """
    if isinstance(run, TrailRun):
        tr, scenario, sim, trail = run, run.scenario, run.sim, run.trail
    else:
        tr, scenario = None, run
        if sim is None or trail is None:
            raise ValueError("trail_metrics: expected a TrailRun, or (scenario, sim, trail)")
    f = trail.field64()
    out = {"time_s": round(float(sim.time), 3), "q": trail.params.q, "T": trail.params.T,
           "stride": trail.params.stride, "coupling": trail.params.coupling,
           "attractiveness": trail.params.attractiveness,
           "visibility": trail.params.visibility,
           "min_V_tr": float(f.min()) if f.size else 0.0,
           "walker_steps_counted": int(trail.usage.sum()),
           "cells_used": int((trail.usage > 0).sum())}
    geo = way_geometry(scenario)
    if geo is None:
        return out
    rec = tr.recorder if tr is not None else None
    field = rec.mean_field if (rec is not None and rec.n_field) else f
    thr = THRESHOLD_FRACTION * pair_depth(scenario) if scenario.trail.q > 0 else math.inf
    if not math.isfinite(thr):
        net = {"length": 0.0, "branches": 0, "spurs_dropped": 0, "area_m2": 0.0}
    else:
        net = network_length(field, trail.origin, trail.resolution, thr, geo["entries"])
    ref = references(geo["kind"], geo["side"], geo["entries"])
    L, Ld, Lm = net["length"], ref["direct_clipped"], ref["minimal_clipped"]
    out.update({"kind": geo["kind"], "side_m": geo["side"], "threshold": thr,
                "network_length_m": round(L, 3), "direct_m": round(Ld, 3),
                "minimal_m": round(Lm, 3), "direct_exact_m": round(ref["direct"], 3),
                "minimal_exact_m": round(ref["minimal"], 3),
                "lambda": round((L - Lm) / (Ld - Lm), 4),
                "branches": net["branches"], "trail_area_m2": round(net["area_m2"], 2),
                "clip_radius_m": CLIP_RADIUS})
    if rec is not None:
        out.update({"on_trail_share": [(t, round(s, 4)) for t, s in rec.on_trail_share()],
                    "min_distance_m": round(rec.dmin, 4) if math.isfinite(rec.dmin) else None,
                    "contact_pair_steps": rec.close_steps,
                    "mean_speed": round(rec.mean_speed, 4),
                    "field_samples": rec.n_field})
    out["walkers_total"] = int(sim.state.next_id)
    if tr is not None:
        out["collapsed_at_s"] = tr.collapsed_at
        out["walkers_now"] = int(sim.state.n)
        out["walkers_free_flow"] = round(tr.expected_walkers(), 2)
        out["trail_force_scale"] = round(pair_depth(scenario) / scenario.trail.sigma, 3)
        out["contacts_per_walker_s"] = round(
            rec.close_steps * sim.params.dt / max(sim.state.next_id, 1), 5) if rec else None
    return out
