"""Both nodes in one process with one executor: ``ped-sim run``.

``run_system(scenario_path, ...)`` starts the simulation node paused and the scenario
node beside it in a private rclpy context, lets the scenario node set up the world and
the crowd over the services (exactly what it does against a separate ``sim_node``),
runs until ``duration`` seconds of sim time have passed since the crowd was placed,
and returns the final Simulation and the counts. With ``record``, every message the
simulation node publishes is also written to an MCAP file through its tap
(``McapWriter.tap``: log time = sim time), so the recording holds exactly what was
published.

ped_sim_ros/bench/node.py measures whether the node sustains a crowd in real time.

DDS discovery stays on this machine unless ROS_AUTOMATIC_DISCOVERY_RANGE is set.
"""
from __future__ import annotations

import math
import time

from rclpy.parameter import Parameter

from ..scenario import load_scenario
from . import context
from .mcap import McapWriter
from .scenario_node import ScenarioNode
from .sim_node import SimNode

#: Wall seconds the scenario node may take to set up the world and the initial crowd.
SETUP_TIMEOUT_S = 120.0


def _sim_overrides(scenario, real_time_factor: float, seed):
    ros = dict(scenario.ros or {})
    out = [Parameter("real_time_factor", value=float(real_time_factor)),
           Parameter("start_paused", value=True),
           Parameter("seed", value=int(scenario.seed if seed is None else seed))]
    if "frame_id" in ros:
        out.append(Parameter("frame_id", value=str(ros["frame_id"])))
    return out


class _Watch:
    """What run_system waits for between executor turns: the scenario set up, then
    ``duration`` s of sim time; progress reported a few times per second. Called, it
    returns True when done, None meanwhile, and raises RuntimeError when the scenario
    failed or was not set up in time."""

    def __init__(self, sim_node, scen_node, duration: float, on_progress):
        self.sim_node, self.scen_node = sim_node, scen_node
        self.duration = duration
        self.on_progress = on_progress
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
            if scen_node.ready:
                self.t_run = scen_node.t0 if scen_node.t0 is not None else sim_node.time
                self.wall_run = time.perf_counter()
                sim_node.pacing.run_until = self.t_run + self.duration
            elif time.perf_counter() - self.wall0 > SETUP_TIMEOUT_S:
                raise RuntimeError(f"scenario {name!r}: not set up after "
                                   f"{SETUP_TIMEOUT_S:g} s (state {scen_node.state})")
            return None
        done = sim_node.time - self.t_run
        now = time.perf_counter()
        if self.on_progress is not None and now - self._last_progress > 0.2:
            self._last_progress = now
            self.on_progress(min(done, self.duration), self.duration, sim_node.engine.n)
        return True if done >= self.duration - 1e-9 else None


def run_system(scenario_path, duration: float | None = None, real_time_factor: float = 0.0,
               record: str | None = None, seed: int | None = None, on_progress=None,
               scenario=None, namespace: str | None = None) -> dict:
    """Run a scenario through the ROS nodes in this process (see the module docstring).

    ``duration``: sim seconds (default: the scenario's). ``real_time_factor``: 0 = as
    fast as possible. ``on_progress(sim_seconds_done, duration, n_walkers)`` is called
    a few times per second. ``scenario``: an already loaded Scenario (then
    ``scenario_path`` may be None). ``namespace``: both nodes' namespace (topics and
    services move with it), e.g. to run beside another simulation in one ROS domain.

    Returns ``{"sim": Simulation, "trail": TrailField | None, "sim_time", "steps",
    "walkers_now", "walkers_total", "spawned", "refused", "frames", "published"
    (per topic), "recorded" (per topic, with ``record``), "real_time_factor_achieved",
    "blocked_steps", "lost_nonfinite"}`` (+ ``"lattice"``: the LatticeModel, for
    ``model: active_walker``). Raises RuntimeError when the scenario
    cannot be set up (a refused world, missing services), KeyboardInterrupt after
    SIGINT or SIGTERM (between two callbacks: the recording is closed whole).
    """
    if scenario is None:
        scenario = load_scenario(scenario_path)
    duration = float(scenario.duration if duration is None else duration)
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration: expected a positive number of seconds, got {duration}")
    if not (math.isfinite(real_time_factor) and real_time_factor >= 0):
        raise ValueError(f"real_time_factor: expected >= 0, got {real_time_factor}")
    writer = None
    if record:
        writer = McapWriter(record, time_source="sim",
                            metadata={"scenario": scenario.name,
                                      "seed": str(scenario.seed if seed is None else seed)})
    try:
        with context.Session([], private=True, loopback=True) as ros:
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
        sim_node = SimNode(context=ros.context, tap=writer.tap if writer else None, **ns,
                           parameter_overrides=_sim_overrides(scenario, real_time_factor, seed),
                           use_global_arguments=False)
        scen_overrides = [Parameter("seed", value=int(-1 if seed is None else seed))]
        scen_node = ScenarioNode(context=ros.context, scenario=scenario,
                                 parameter_overrides=scen_overrides,
                                 use_global_arguments=False, **ns)
        watch = _Watch(sim_node, scen_node, duration, on_progress)
        if ros.spin(sim_node, scen_node, until=watch, poll_s=0.05) is None:
            raise KeyboardInterrupt   # stopped by a signal
        if on_progress is not None:
            on_progress(duration, duration, sim_node.engine.n)
        wall = max(time.perf_counter() - (watch.wall_run or watch.wall0), 1e-9)
        sim = sim_node.sim
        out = {
            "sim": sim, "trail": sim_node.trail,
            "sim_time": round(sim_node.time, 9), "steps": sim_node.stats["steps"],
            "walkers_now": int(sim_node.engine.n), "walkers_total": int(sim.state.next_id),
            "spawned": len(scen_node.spawned), "refused": int(scen_node.refused),
            "frames": sim_node.stats["frames"], "published": dict(sim_node.published),
            "real_time_factor_achieved": round((sim_node.time - watch.t_run) / wall, 3),
            "blocked_steps": int(sim.blocked_steps),
            "lost_nonfinite": sim_node.stats["lost_nonfinite"],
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
