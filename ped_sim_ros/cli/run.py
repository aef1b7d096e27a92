"""``ped-sim run``: the main job.

By default it brings up the simulation node and the scenario node in one process
(``ped_sim_ros.ros.system``), records everything to MCAP if asked and draws the final
state. ``--headless`` runs the same scenario on the physics core alone (no rclpy
needed), which is also what experiments and benchmarks use. A ``model: active_walker``
scenario runs the lattice model (``studies.nondirected``).
"""
from __future__ import annotations

import json
import math
import sys
import time

import numpy as np

from ped_sim_ros.cli.scenario_arg import load_scenario_arg
from ped_sim_ros.core.sim import ScenarioRun
from ped_sim_ros.core.trail import TrailField
from ped_sim_ros.studies.figures import draw_crowd, draw_trail_picture
from ped_sim_ros.studies.nondirected import run_lattice_scenario
from ped_sim_ros.studies.progress import Progress
from ped_sim_ros.studies.way_systems.run import trail_metrics


def add_arguments(p) -> None:
    p.add_argument("scenario", nargs="?", default=None,
                   help="scenario YAML (default: the bundled config/default.yaml)")
    p.add_argument("--duration", type=float, default=None, help="simulated seconds")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.add_argument("--picture", default=None, help="write a PNG of the final state")
    p.add_argument("--record", default=None, help="record all topics to this MCAP file")
    p.add_argument("--real-time-factor", type=float, default=0.0,
                   help="1 = real time, 0 = as fast as possible (default)")
    p.add_argument("--headless", action="store_true",
                   help="physics only, no ROS nodes (no rclpy needed)")
    p.add_argument("--json", action="store_true", help="print the run's metrics as JSON")


def run_headless(scenario, duration=None, seed=None, progress=True):
    """Run a social-force scenario on the core alone. Returns the ScenarioRun and its
    TrailField (None without trails)."""
    run = ScenarioRun(scenario, seed=seed)
    trail = None
    if scenario.trail.enabled:
        trail = TrailField(scenario.trail, scenario.world.bounds)
        trail.attach(run.sim)
    total = float(duration if duration is not None else scenario.duration)
    bar = Progress(total) if progress else None
    dt = run.sim.params.dt
    steps = int(round(total / dt))          # whole steps: the run ends on the step grid
    per_chunk = max(1, int(round(1.0 / dt)))
    done = 0
    while done < steps:
        k = min(per_chunk, steps - done)
        run.advance_steps(k)
        done += k
        if bar:
            bar.update(run.sim.time, f"{run.sim.state.n} walkers")
    if bar:
        bar.close()
    return run, trail


def picture_of_run(path, scenario, sim, title=None):
    """The final state of a social-force run: walkers, walls, sources and goals."""
    st = sim.state
    areas = []
    for f in scenario.flows:
        areas.append(f.source)
        areas.extend(f.goals or [])
    draw_crowd(path, st.pos, st.vel, st.flow, segments=sim.segments,
               bounds=scenario.world.bounds,
               title=title or f"{scenario.name}: t = {sim.time:.1f} s, {st.n} walkers",
               flow_names=[f.name for f in scenario.flows], areas=areas)


def main(args) -> int:
    scenario, err = load_scenario_arg(args.scenario)
    if err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.duration is not None and (not math.isfinite(args.duration) or args.duration <= 0):
        print(f"error: --duration: expected a positive number of seconds, got "
              f"{args.duration}", file=sys.stderr)
        return 2
    if scenario.model == "active_walker":
        res = run_lattice_scenario(scenario.path or scenario, picture=args.picture,
                                   seed=args.seed)
        _report(args, res, scenario)
        return 0
    t0 = time.perf_counter()
    if args.headless:
        run, trail = run_headless(scenario, args.duration, args.seed)
        sim = run.sim
        result = {"scenario": scenario.name, "mode": "headless", "sim_time": sim.time,
                  "walkers_now": int(sim.state.n), "walkers_total": int(sim.state.next_id),
                  "blocked_steps": int(sim.blocked_steps)}
    else:
        # rclpy takes seconds to import and is optional: only ROS runs load it
        from ped_sim_ros.ros.system import run_system
        bar = Progress(float(args.duration or scenario.duration))
        out = run_system(scenario.path, duration=args.duration,
                         real_time_factor=args.real_time_factor, record=args.record,
                         seed=args.seed,
                         on_progress=lambda done, total, n: bar.update(done, f"{n} walkers"))
        bar.close()
        sim = out.pop("sim")
        trail = out.pop("trail", None)
        result = {"scenario": scenario.name, "mode": "ros", **out}
    result["wall_time_s"] = round(time.perf_counter() - t0, 3)
    if trail is not None:
        try:
            result["trail"] = trail_metrics(scenario, sim, trail)
        except Exception as e:  # metrics are a bonus, never lose the run for them
            result["trail_error"] = str(e)
    if args.picture:
        if trail is not None:
            # trail scenarios: the field in grey (paper Fig. 5 style), entries marked
            entries = []
            for f in scenario.flows:  # one mark per entry point (flows share sources)
                c = tuple(np.round(np.asarray(f.source.center, float), 6))
                if c not in entries:
                    entries.append(c)
            draw_trail_picture(sim, trail, args.picture, entries=entries,
                               title=f"{scenario.name}: trail potential at "
                                     f"t = {sim.time:.0f} s")
        else:
            picture_of_run(args.picture, scenario, sim)
        result["picture"] = args.picture
    if args.record:
        result["record"] = args.record
    _report(args, result, scenario)
    return 0


def _report(args, result, scenario) -> None:
    if args.json:
        print(json.dumps(result, indent=2, default=_jsonable))
        return
    print(f"scenario {scenario.name}:")
    for k, v in result.items():
        if k == "scenario":
            continue
        print(f"  {k}: {v}")


def _jsonable(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)
