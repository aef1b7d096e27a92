"""Both nodes in one process with one executor: ``ped-sim run``.

``run_system(scenario_path, ...)`` starts the simulation node paused and the scenario
node beside it in a private rclpy context, lets the scenario node set up the world and
the crowd over the services (exactly what it does against a separate ``sim_node``),
and runs until ``duration`` seconds of sim time have passed since the crowd was placed
or until SIGINT / SIGTERM (Ctrl-C, a launch system), whichever comes first; then it
returns the final Simulation and the counts. With ``record``, every message the
simulation node publishes is also written to an MCAP file through its tap
(``McapWriter.tap``: log time = sim time), so the recording holds exactly what was
published, and it is finalised however the run ends.

How long and how fast (``ped-sim run`` in ROS mode, docs/ros_interface.md):

* duration: the ``duration`` argument (``--duration``) wins over the scenario's
  ``duration``; with neither the run goes on until stopped. The scenario node's flows
  stop at the same time.
* real-time factor: the ``real_time_factor`` argument (``--real-time-factor``) wins over
  the scenario's ``ros: real_time_factor``, which wins over the simulation node's
  parameter (``--ros-args -p`` / ``--params-file``, default 1 = real time). None leaves
  the choice to the latter two.
* ``ros_args`` (what follows ``--ros-args``) reach both nodes as a console script's
  command line would: namespace and remaps, ``-p``, ``--params-file`` (a file keyed
  ``/**/ped_sim`` reaches the simulation node only; ``-p`` reaches both, each taking
  the parameters it declares).

ped_sim_ros/bench/node.py measures whether the node sustains a crowd in real time.

DDS discovery stays on this machine unless ROS_AUTOMATIC_DISCOVERY_RANGE is set.
"""
from __future__ import annotations

import math
import os
import time

from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter

from ..scenario import load_scenario
from . import context
from .mcap import McapWriter
from .scenario_node import ScenarioNode
from .sim_node import SimNode

#: Wall seconds the scenario node may take to set up the world and the initial crowd.
SETUP_TIMEOUT_S = 120.0


def _sim_overrides(scenario, seed):
    ros = dict(scenario.ros or {})
    out = [Parameter("start_paused", value=True),
           Parameter("seed", value=int(scenario.seed if seed is None else seed))]
    if "frame_id" in ros:
        out.append(Parameter("frame_id", value=str(ros["frame_id"])))
    return out


def _input_files(scenario_path, scenario) -> list[str]:
    """The files a run reads (never written over by ``record``): the scenario and
    its Nav2 map YAML (relative to the scenario file, as the loader resolves it)."""
    out = [os.fspath(p) for p in (scenario_path, getattr(scenario, "path", None)) if p]
    map_file = getattr(getattr(scenario, "world", None), "map_file", None)
    if map_file:
        mp = os.path.expanduser(map_file)
        if not os.path.isabs(mp) and out:
            mp = os.path.join(os.path.dirname(os.path.abspath(out[0])), mp)
        out.append(mp)
    return out


class _Watch:
    """What run_system waits for between executor turns: the scenario set up, then
    ``duration`` s of sim time (None: for ever); progress reported a few times per
    second. Called, it returns True when done, None meanwhile, and raises RuntimeError
    when the scenario failed or was not set up in time. Once the scenario runs, a
    ``real_time_factor`` that is not None is set on the simulation node (over the
    scenario's ``ros:``)."""

    def __init__(self, sim_node, scen_node, duration: float | None, on_progress,
                 real_time_factor: float | None = None):
        self.sim_node, self.scen_node = sim_node, scen_node
        self.duration = duration
        self.on_progress = on_progress
        self.real_time_factor = real_time_factor
        self.wall0 = time.perf_counter()
        self.t_run = None          # sim time at which the scenario started running
        self.wall_run = None
        self._last_progress = 0.0

    def __call__(self):
        sim_node, scen_node = self.sim_node, self.scen_node
        name = scen_node.scenario.name
        if scen_node.state == "failed":
            raise RuntimeError(f"scenario {name!r}: {scen_node.error}")
        if self.t_run is None:
            if scen_node.state in ("running", "finished"):
                self.t_run = scen_node.t0 if scen_node.t0 is not None else sim_node.time
                self.wall_run = time.perf_counter()
                if self.real_time_factor is not None:
                    res, = sim_node.set_parameters([Parameter(
                        "real_time_factor", value=float(self.real_time_factor))])
                    if not res.successful:
                        raise RuntimeError(f"real_time_factor: {res.reason}")
                if self.duration is not None:
                    sim_node.pacing.run_until = self.t_run + self.duration
            elif time.perf_counter() - self.wall0 > SETUP_TIMEOUT_S:
                raise RuntimeError(f"scenario {name!r}: not set up after "
                                   f"{SETUP_TIMEOUT_S:g} s (state {scen_node.state})")
            return None
        done = sim_node.time - self.t_run
        now = time.perf_counter()
        if self.on_progress is not None and now - self._last_progress > 0.2:
            self._last_progress = now
            self.on_progress(done if self.duration is None else min(done, self.duration),
                             self.duration, sim_node.engine.n)
        if self.duration is None or done < self.duration - 1e-9:
            return None
        # the end: once the scenario node has seen it and placed what fell due by then
        # (the arrivals at the duration itself, as the headless run places them)
        return True if scen_node.caught_up(sim_node.time) else None


def run_duration(scenario, duration: float | None) -> float | None:
    """Sim seconds a ROS run lasts: ``duration`` if given, else the scenario's if it
    sets one, else None (until stopped)."""
    if duration is None:
        return float(scenario.duration) if scenario.duration_set else None
    duration = float(duration)
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration: expected a positive number of seconds, got {duration}")
    return duration


def run_system(scenario_path, duration: float | None = None,
               real_time_factor: float | None = 0.0, record: str | None = None,
               seed: int | None = None, on_progress=None, scenario=None,
               namespace: str | None = None, ros_args: list[str] | None = None,
               overwrite: bool = False, bag_dir: bool = False) -> dict:
    """Run a scenario through the ROS nodes in this process (see the module docstring).

    ``duration``: sim seconds (default: the scenario's, if it sets one; else until
    SIGINT / SIGTERM). ``real_time_factor``: 0 = as fast as possible (the default here;
    ``ped-sim run`` passes None, real time unless told otherwise). ``on_progress(
    sim_seconds_done, duration or None, n_walkers)`` is called a few times per second.
    ``scenario``: an already loaded Scenario (then ``scenario_path`` may be None).
    ``namespace``: both nodes' namespace (topics and services move with it, /clock
    does not: pass ``ros_args=["-p", "clock_topic:=..."]`` to run beside another
    simulation in one ROS domain). ``ros_args``: ROS command-line arguments for both
    nodes (``-r``, ``-p``, ``--params-file``; a leading ``--ros-args`` is optional).
    ``overwrite``: replace an existing ``record`` file (default: McapWriteError);
    the scenario file itself is never written over. ``bag_dir``: ``record`` is a
    rosbag2 bag directory (``record/<name>_0.mcap`` + ``metadata.yaml``).

    Returns ``{"sim": Simulation, "trail": TrailField | None, "sim_time", "steps",
    "walkers_now", "walkers_total", "spawned", "refused", "frames", "published"
    (per topic), "recorded" (per topic, with ``record``), "real_time_factor_achieved",
    "blocked_steps", "lost_nonfinite", "stopped_by"}`` (+ ``"lattice"``: the
    LatticeModel, for ``model: active_walker``). ``stopped_by`` is the signal that
    ended the run (SIGINT, SIGTERM) or None (it reached its duration). Raises
    RuntimeError when the scenario cannot be set up (a refused world, missing
    services), ValueError for a bad argument (one line naming it).
    """
    if scenario is None:
        scenario = load_scenario(scenario_path)
    duration = run_duration(scenario, duration)
    if real_time_factor is not None and not (math.isfinite(real_time_factor)
                                             and 0 <= real_time_factor <= 1000):
        raise ValueError(f"real_time_factor: expected a number in [0, 1000], got "
                         f"{real_time_factor}")
    args = ["ped-sim"]
    if ros_args:
        args += ([] if ros_args[0] == "--ros-args" else ["--ros-args"]) + list(ros_args)
    writer = None
    if record:
        writer = McapWriter(record, time_source="sim", overwrite=overwrite, bag_dir=bag_dir,
                            inputs=_input_files(scenario_path, scenario),
                            metadata={"scenario": scenario.name,
                                      "seed": str(scenario.seed if seed is None else seed)})
    try:
        with context.Session(args, private=True, loopback=True, hard_exit="ped-sim run",
                             hard_exit_code=1 if writer is not None else 0) as ros:
            return _run(ros, scenario, duration, real_time_factor, writer, seed,
                        on_progress, namespace)
    finally:
        if writer is not None:
            writer.close()


def _run(ros, scenario, duration, real_time_factor, writer, seed, on_progress,
         namespace) -> dict:
    sim_node = scen_node = None
    try:
        ns = {"namespace": namespace} if namespace else {}
        scen_overrides = [Parameter("seed", value=int(-1 if seed is None else seed))]
        if duration is not None:
            scen_overrides.append(Parameter("duration", value=float(duration)))
        try:
            sim_node = SimNode(context=ros.context, tap=writer.tap if writer else None,
                               parameter_overrides=_sim_overrides(scenario, seed), **ns)
            scen_overrides.append(Parameter("clock_topic",
                                            value=sim_node.params("clock_topic")))
            scen_node = ScenarioNode(context=ros.context, scenario=scenario,
                                     parameter_overrides=scen_overrides, **ns)
        except ParameterException as e:   # -p / --params-file: wrong type or range
            raise ValueError(context.one_line(e)) from None
        watch = _Watch(sim_node, scen_node, duration, on_progress, real_time_factor)
        stopped = ros.spin(sim_node, scen_node, until=watch, poll_s=0.05) is None
        if stopped and ros.signal is None:
            raise RuntimeError("the ROS context was shut down from outside")
        if on_progress is not None and not stopped:
            on_progress(duration, duration, sim_node.engine.n)
        t_run = watch.t_run if watch.t_run is not None else sim_node.time
        wall = max(time.perf_counter() - (watch.wall_run or watch.wall0), 1e-9)
        sim = sim_node.sim
        out = {
            "sim": sim, "trail": sim_node.trail,
            "sim_time": round(sim_node.time, 9), "steps": sim_node.stats["steps"],
            "walkers_now": int(sim_node.engine.n), "walkers_total": int(sim.state.next_id),
            "spawned": len(scen_node.spawned), "refused": int(scen_node.refused),
            "frames": sim_node.stats["frames"], "published": dict(sim_node.published),
            "real_time_factor_achieved": round((sim_node.time - t_run) / wall, 3),
            "blocked_steps": int(sim.blocked_steps),
            "lost_nonfinite": sim_node.stats["lost_nonfinite"],
            "stopped_by": ros.signal if stopped else None,
        }
        if sim_node.engine.kind == "active_walker":
            out["lattice"] = sim_node.engine.model   # the LatticeModel (walkers, field)
        if writer is not None:
            writer.flush()
            out["recorded"] = writer.counts
        return out
    finally:
        for n in (scen_node, sim_node):
            if n is not None:
                n.destroy_node()
