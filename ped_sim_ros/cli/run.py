"""``ped-sim run``: the main job.

By default it brings up the simulation node and the scenario node in one process
(``ped_sim_ros.ros.system``), records everything to MCAP if asked and draws the final
state. ``--headless`` runs the same scenario on the physics core alone (no rclpy
needed), which is also what experiments and benchmarks use. A ``model: active_walker``
scenario runs the lattice model (``studies.nondirected``). ``--trajectories OUT`` also
writes the walkers' trajectories for PedPy / JuPedSim (``trajectories.commands``):
headless from frames of the core, with ROS from the run's MCAP recording (a temporary
one without ``--record``).

In ROS mode it behaves as a ROS process: real time unless ``--real-time-factor`` (or the
scenario's ``ros:``) says otherwise; it runs for ``--duration`` s of sim time, else for
the scenario's ``duration`` if the file sets one, else until Ctrl-C / SIGTERM, and a
signal ends it like the end of its duration (recording finalised, summary printed,
exit 0; a second signal aborts: 130). ``--ros-args ...`` (the rest of the command line)
reaches both nodes. Headless runs the scenario's duration (default 60 s) as fast as
possible, as before.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from ped_sim_ros.cli.outputs import file_problem, first_problem
from ped_sim_ros.cli.scenario_arg import load_scenario_arg
from ped_sim_ros.cli.trajectories_arg import add_trajectory_arguments
from ped_sim_ros.core.scenario_run import ScenarioRun
from ped_sim_ros.core.trail import TrailField
from ped_sim_ros.ros.mcap.errors import McapWriteError
from ped_sim_ros.scenario.guard import MEMORY_HELP, check_cli
from ped_sim_ros.scenario.limits import MAX_WALKERS
from ped_sim_ros.studies.figures import draw_crowd, draw_trail_picture
from ped_sim_ros.studies.nondirected import run_lattice_scenario
from ped_sim_ros.studies.progress import Progress
from ped_sim_ros.studies.way_systems.run import trail_metrics
from ped_sim_ros.trajectories.commands import (check_run_output, recorder_for,
                                               temporary_record_path, write_from_recording,
                                               write_headless)
from ped_sim_ros.trajectories.table import ExportError, TrajectoryError


def add_arguments(p) -> None:
    p.add_argument("scenario", nargs="?", default=None,
                   help="scenario YAML (default: the bundled config/default.yaml)")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated seconds (wins over the scenario's duration); in ROS "
                   "mode without either, run until Ctrl-C")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.add_argument("--picture", default=None, help="write a PNG of the final state")
    p.add_argument("--record", default=None, help="record all topics to this MCAP file")
    p.add_argument("--real-time-factor", type=float, default=None,
                   help="ROS mode: sim seconds per wall second, 0 = as fast as possible "
                   "(default: the scenario's ros: real_time_factor, else the node's "
                   "parameter: 1 = real time)")
    p.add_argument("--headless", action="store_true",
                   help="physics only, no ROS nodes (no rclpy needed)")
    p.add_argument("--json", action="store_true", help="print the run's metrics as JSON")
    p.add_argument("--memory-budget", default=None, metavar="SIZE", help=MEMORY_HELP)
    add_trajectory_arguments(p)
    p.add_argument("--ros-args", nargs=argparse.REMAINDER, default=None, dest="ros_args",
                   metavar="ARG", help="the rest: ROS arguments for both nodes "
                   "(-r __ns:=/crowd, -p name:=value, --params-file F.yaml)")


def run_headless(scenario, duration=None, seed=None, progress=True, attach=None):
    """Run a social-force scenario on the core alone. Returns the ScenarioRun and its
    TrailField (None without trails). ``attach(run)`` is called before the first step
    (a trajectory recorder)."""
    run = ScenarioRun(scenario, seed=seed, max_walkers=MAX_WALKERS)  # the ROS node's cap
    if attach is not None:
        attach(run)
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


def _check_outputs(args, scenario) -> str | None:
    """``--record`` and ``--picture`` before the run (cli/outputs.py): refused where
    nothing would be written (``--record`` needs the ROS nodes: headless and lattice
    runs publish no messages), over an input or an existing file without
    ``--overwrite``, or where they cannot be written. None when all is well."""
    if args.record and (args.headless or scenario.model == "active_walker"):
        why = "--headless runs the core without ROS" if args.headless else \
            f"{scenario.name} is a lattice model (model: active_walker)"
        return (f"--record: nothing would be recorded: {why}, and a recording holds the "
                "ROS nodes' messages; run without --headless to record")
    inputs = scenario.input_files()
    return first_problem(*(file_problem(flag, path, args.overwrite, inputs)
                           for flag, path in (("--record", args.record),
                                              ("--picture", args.picture)) if path))


def main(args) -> int:
    scenario, err = load_scenario_arg(args.scenario)
    if err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.duration is not None and (not math.isfinite(args.duration) or args.duration <= 0):
        print(f"error: --duration: expected a positive number of seconds, got "
              f"{args.duration}", file=sys.stderr)
        return 2
    rtf = args.real_time_factor
    if rtf is not None and not (math.isfinite(rtf) and 0 <= rtf <= 1000):
        print(f"error: --real-time-factor: expected a number in [0, 1000], got {rtf}",
              file=sys.stderr)
        return 2
    if args.ros_args is not None and (args.headless or scenario.model == "active_walker"):
        print("error: --ros-args: only for a ROS run (not --headless, not an "
              "active_walker scenario)", file=sys.stderr)
        return 2
    lattice_steps, err = check_cli(scenario, args)  # overrides and memory (limits)
    if err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if scenario.model == "active_walker" and args.trajectories:
        print(f"error: --trajectories: {scenario.name} is a lattice model (model: "
              "active_walker): its walkers hop between lattice sites in unit time steps, "
              "with no sim time or walkable area to write for PedPy", file=sys.stderr)
        return 2
    if args.trajectories:
        try:       # before the run: an output that exists or cannot be written
            check_run_output(args.trajectories, args.trajectory_rate, args.overwrite,
                             args.record)
        except (TrajectoryError, ExportError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    err = _check_outputs(args, scenario)
    if err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    traj_error = None
    if scenario.model == "active_walker":
        res = run_lattice_scenario(scenario, picture=args.picture, seed=args.seed,
                                   steps=lattice_steps)
        _report(args, res, scenario)
        return 0
    t0 = time.perf_counter()
    if args.headless:
        if scenario.robots:    # said, not silently dropped: robots need the ROS node
            print(f"warning: robots: {len(scenario.robots)} robot(s) in {scenario.name} "
                  "are not simulated by --headless (built-in robots are driven by "
                  "<robot>/cmd_vel through the ROS node); run without --headless",
                  file=sys.stderr)
        recs = []      # the trajectory recorder, attached before the first step
        hook = (lambda r: recs.append(recorder_for(r, args.trajectory_rate))) \
            if args.trajectories else None
        run, trail = run_headless(scenario, args.duration, args.seed, attach=hook)
        sim = run.sim
        result = {"scenario": scenario.name, "mode": "headless", "sim_time": sim.time,
                  "walkers_now": int(sim.state.n), "walkers_total": int(sim.state.next_id),
                  "blocked_steps": int(sim.blocked_steps)}
        if recs:
            traj_error = _trajectories(result, write_headless, recs[0], scenario,
                                       args.trajectories, args.overwrite)
    else:
        # rclpy takes seconds to import and is optional: only ROS runs load it
        from ped_sim_ros.ros.system import run_duration, run_system
        total = run_duration(scenario, args.duration)
        bar = Progress(total) if total is not None else _Ticker()
        record = args.record or (temporary_record_path() if args.trajectories else None)
        try:
            out = run_system(scenario.path, duration=args.duration, real_time_factor=rtf,
                             record=record, seed=args.seed, ros_args=args.ros_args,
                             overwrite=args.overwrite,
                             on_progress=lambda done, _total, n: bar.update(
                                 done, f"{n} walkers"))
        except McapWriteError as e:
            bar.close()
            print(f"error: --record: {e}", file=sys.stderr)
            return 2
        except (ValueError, RuntimeError) as e:   # bad ROS arguments, a refused scenario
            bar.close()
            print(f"error: {e}", file=sys.stderr)
            return 2 if isinstance(e, ValueError) else 1
        bar.close()
        sim = out.pop("sim")
        trail = out.pop("trail", None)
        result = {"scenario": scenario.name, "mode": "ros", **out}
        if args.trajectories:
            traj_error = _trajectories(result, write_from_recording, record, scenario,
                                       args.trajectories, args.trajectory_rate,
                                       args.overwrite, record != args.record)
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
    if traj_error:
        print(f"error: {traj_error}", file=sys.stderr)
        return 2
    return 0


def _trajectories(result: dict, write, *args) -> str | None:
    """Call a trajectory writer of ``trajectories.commands``, its fields into
    ``result``; the one-line error if it failed (the run's results are still
    reported)."""
    try:
        result.update(write(*args))
    except (TrajectoryError, ExportError) as e:
        return str(e)
    return None


class _Ticker:
    """The progress line of a run without an end: sim seconds so far (terminal only)."""

    def __init__(self, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.last = 0.0

    def update(self, done: float, extra: str = "") -> None:
        now = time.perf_counter()
        if self.tty and now - self.last >= 0.2:
            self.last = now
            self.stream.write(f"\rsim {done:9.1f} s {extra} (Ctrl-C to stop)   ")
            self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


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
