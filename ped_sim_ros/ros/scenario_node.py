"""The scenario node ``scenario``: a scenario file played into the simulation node.

It is the only thing that injects walkers in ``ped-sim run``, and it does so through
the simulation node's public interface only (what any other ROS program could do):

1. wait for the services ``pause``, ``set_map``, ``reset``, ``spawn`` and
   ``<sim_node>/set_parameters_atomically`` (giving up after ``wait_timeout`` s);
2. pause the simulation, send the world's grid with ``set_map`` (a 0 x 0 grid when the
   scenario has no Nav2 map; not with ``set_map:=false``, when the simulation node was
   started with the scenario's world, as ``ped-sim run`` does), then in one atomic
   parameter change the world's vector part (``world.*``), the model and its
   parameters (``social_force.*``, ``trail.*``, ``model``, ``lattice.*``), the seed and
   the scenario's ``ros:`` settings; reset
   (an empty crowd, fresh random numbers from the seed);
3. spawn the initial crowd (one spawn item per flow: ``source`` + ``count``), unpause;
4. on every ``/clock`` message, spawn the arrivals of each flow that fell due
   (``core.flows.FlowScheduler``: Poisson or regular, seeded, the same schedule as the
   headless runner), times counted from the sim time at which the crowd was placed;
5. at the scenario's ``duration`` of sim time after that (the ``duration`` parameter
   overrides it; a scenario that sets none has flows until the node stops), stop the
   flows and say so in the log (state ``finished``; the node stays up).

Time: the flows follow the simulation's ``/clock`` messages, so they run at their
sim-time rates whatever ``use_sim_time`` says, and a paused simulation freezes them.
The node's one timer (waiting for the services) runs on the steady clock
(ros/pacing.py), so with ``use_sim_time`` true it does not wait for a ``/clock`` that a
paused simulation never advances.

Every refusal the simulation returns is logged with its reason and counted.
Parameters: ``scenario_file`` (path), ``sim_node`` (name of the simulation node,
``ped_sim``), ``seed`` (-1 = the scenario's), ``unpause`` (true), ``reset_first``
(true), ``wait_timeout`` (30 s, 0 = forever), ``duration`` (0 = the scenario's),
``set_map`` (true), ``clock_topic`` (``/clock``, absolute as the simulation node's).
"""
from __future__ import annotations

import json
import math
import sys
import time

from nav_msgs.srv import SetMap
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool, Trigger

from ..core import fleet
from ..core.lattice_params import LatticeParams
from ..core.flows import FlowScheduler
from ..scenario import ScenarioError, load_scenario
from . import context, pacing
from . import services as sv
from . import world as wd
from .parameters import as_parameters

#: scenario ``ros:`` keys forwarded to the simulation node's parameters.
ROS_KEYS = ("publish_rate", "trail_rate", "real_time_factor", "publish_markers",
            "marker_scale", "map_resolution", "robot_odometry_topics", "robot_pose_topics",
            "robot_radius", "robot_sensors", "walker_body_radius", "social_metrics_rate")


def flow_item(flow, index: int, count: int) -> dict:
    """The spawn mapping (services.py) for ``count`` walkers of ``flow``."""
    d = {"source": flow.source.to_dict(), "count": int(count), "flow": int(index),
         "goal_radius": float(flow.goal_radius), "on_arrival": flow.on_arrival}
    if flow.direction is not None:
        d["direction"] = [float(v) for v in flow.direction]
    else:
        d["goals"] = [g.to_dict() for g in flow.goals]
    if flow.speed:
        d["speed"] = {k: float(v) for k, v in flow.speed.items()}
    return d


def scenario_parameters(scenario, seed: int | None = None) -> list[Parameter]:
    """The simulation node's parameters that make it run ``scenario`` (the world's
    vector part, the model, the seed, the ``ros:`` settings)."""
    out = (as_parameters(scenario.social_force, "social_force")
           + as_parameters(scenario.trail, "trail"))
    out.append(Parameter("model", value=scenario.model))
    if scenario.model == "active_walker":
        out += as_parameters(LatticeParams.from_dict(dict(scenario.lattice)), "lattice")
    if scenario.world is not None:
        out += wd.as_parameters(scenario.world)
    out.append(Parameter("seed", value=int(scenario.seed if seed is None else seed)))
    if getattr(scenario, "robots", None):       # the scenario's built-in robots
        out.append(Parameter("robots", value=[json.dumps(fleet.as_dict(r))
                                              for r in scenario.robots]))
    for k in ROS_KEYS:
        if k in (scenario.ros or {}):
            v = scenario.ros[k]
            if isinstance(v, int) and not isinstance(v, bool):
                v = float(v)  # the node's rates and sizes are doubles
            if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                v = [json.dumps(x) for x in v]   # robot_sensors: one mapping per string
            out.append(Parameter(k, value=v))
    return out


def map_request(world) -> SetMap.Request:
    """SetMap request with the scenario's Nav2 grid, or a 0 x 0 grid (= no grid)."""
    req = SetMap.Request()
    req.map.header.frame_id = ""
    if world is not None and world.map is not None:
        sv.grid_to_msg(world.map, req.map)
    return req


class ScenarioNode(Node):
    """The ``scenario`` node. ``scenario``: an already loaded Scenario (``ped-sim run``
    passes it); otherwise the ``scenario_file`` parameter is loaded."""

    def __init__(self, node_name: str = "scenario", *, scenario=None, **node_kwargs):
        super().__init__(node_name, **node_kwargs)
        self.declare_parameter("scenario_file", "", ParameterDescriptor(
            description="scenario YAML (docs/scenario_format.md)", read_only=True))
        self.declare_parameter("sim_node", "ped_sim", ParameterDescriptor(
            description="name of the simulation node (its parameter services)",
            read_only=True))
        self.declare_parameter("seed", -1, ParameterDescriptor(
            description="seed of the flows and the simulation; -1 = the scenario's",
            read_only=True))
        self.declare_parameter("unpause", True, ParameterDescriptor(
            description="unpause the simulation once the initial crowd is in",
            read_only=True))
        self.declare_parameter("reset_first", True, ParameterDescriptor(
            description="reset the simulation (empty crowd, reseeded) before the scenario",
            read_only=True))
        self.declare_parameter("wait_timeout", 30.0, ParameterDescriptor(
            description="seconds to wait for the simulation's services; 0 = forever",
            read_only=True))
        self.declare_parameter("duration", 0.0, ParameterDescriptor(
            description="sim seconds the flows run after the initial crowd is placed; 0 = "
            "the scenario's duration (none set: until the node stops)", read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1e9)]))
        self.declare_parameter("set_map", True, ParameterDescriptor(
            description="send the world's grid with set_map; false when the simulation "
            "node was started with the scenario's world (ped-sim run)", read_only=True))
        self.declare_parameter("clock_topic", pacing.CLOCK_TOPIC, ParameterDescriptor(
            description="topic of the simulation's sim time (its clock_topic)",
            read_only=True))
        if scenario is None:
            scenario = self._load(self.get_parameter("scenario_file").value)
        self.scenario = scenario
        seed = self.get_parameter("seed").value
        self.seed = scenario.seed if seed is None or seed < 0 else int(seed)
        self.schedule = FlowScheduler(scenario.flows, self.seed)
        d = float(self.get_parameter("duration").value)
        #: sim seconds of flows after the crowd is placed (None: until stopped)
        self.duration = d if d > 0 else (scenario.duration if scenario.duration_set
                                         else None)

        sim = self.get_parameter("sim_node").value
        self.cli_pause = self.create_client(SetBool, "pause")
        self.cli_map = self.create_client(SetMap, "set_map")
        self.cli_reset = self.create_client(Trigger, "reset")
        self.cli_spawn = self.create_client(SetParameters, "spawn")
        self.cli_params = self.create_client(SetParametersAtomically,
                                             f"{sim}/set_parameters_atomically")
        clock = pacing.checked_topic(self, self.get_parameter("clock_topic").value,
                                     "clock_topic")
        self.create_subscription(Clock, clock, self._on_clock, 10)

        self.state = "waiting"       # waiting, setting up, running, finished, failed
        self.error: str | None = None
        self.clock: float | None = None
        self.t0: float | None = None
        #: the initial crowd is in: unpause at the next (paused, so exact) /clock
        self._unpause_at_clock = False
        self.requested = 0           # walkers asked for
        self.spawned: list[int] = []  # ids placed
        self.refused = 0             # walkers not placed
        self.arrivals: list[tuple[float, int, int, int]] = []  # (t, flow, asked, placed)
        self._in_flight = 0
        self._t_wait = time.monotonic()
        self._timer = self.create_timer(0.05, self._on_wait, clock=pacing.wall_clock())
        until = f"{self.duration:g} s" if self.duration is not None else "until stopped"
        self.get_logger().info(f"scenario {scenario.name!r}: {len(scenario.flows)} flows "
                               f"({until}), seed {self.seed}; waiting for the simulation's "
                               "services")

    @staticmethod
    def _load(path: str):
        if not path:
            raise ValueError("scenario_file: expected the path of a scenario YAML, got ''")
        return load_scenario(path)

    @property
    def ready(self) -> bool:
        """The initial crowd is in and the flows are running."""
        return self.state == "running"

    def caught_up(self, t: float) -> bool:
        """Has it seen sim time ``t`` on the clock, with no spawn request in flight? (Then
        every arrival due by ``t`` is placed.)"""
        return self.clock is not None and self.clock >= t - 1e-9 and self._in_flight == 0

    # ---------------------------------------------------------------- set-up
    def _on_wait(self) -> None:
        clients = (self.cli_pause, self.cli_map, self.cli_reset, self.cli_spawn,
                   self.cli_params)
        if all(c.service_is_ready() for c in clients):
            self.destroy_timer(self._timer)
            self.state = "setting up"
            self._call(self.cli_pause, SetBool.Request(data=True), self._paused)
            return
        timeout = self.get_parameter("wait_timeout").value
        if timeout > 0 and time.monotonic() - self._t_wait > timeout:
            self.destroy_timer(self._timer)
            missing = [c.srv_name for c in clients if not c.service_is_ready()]
            self._fail(f"the simulation's services {', '.join(missing)} did not appear "
                       f"within {timeout:g} s (is sim_node running, same ROS_DOMAIN_ID and "
                       "namespace?)")

    def _call(self, client, request, then) -> None:
        fut = client.call_async(request)
        fut.add_done_callback(lambda f: self._done(f, client.srv_name, then))

    def _done(self, fut, name: str, then) -> None:
        if fut.exception() is not None:
            self._fail(f"{name}: {fut.exception()}")
            return
        then(fut.result())

    def _fail(self, reason: str) -> None:
        self.state = "failed"
        self.error = reason
        self.get_logger().error(f"scenario {self.scenario.name!r} stopped: {reason}")

    def _paused(self, _resp) -> None:
        if self.get_parameter("set_map").value:
            self._call(self.cli_map, map_request(self.scenario.world), self._map_set)
        else:
            self._map_set(None)

    def _map_set(self, resp) -> None:
        if resp is not None and not resp.success:
            self._fail("the simulation refused the world's map (its log says why)")
            return
        req = SetParametersAtomically.Request()
        req.parameters = [p.to_parameter_msg() for p in
                          scenario_parameters(self.scenario, self.seed)]
        self._call(self.cli_params, req, self._params_set)

    def _params_set(self, resp) -> None:
        if not resp.result.successful:
            self._fail(f"the simulation refused the scenario's parameters: "
                       f"{resp.result.reason}")
            return
        if self.get_parameter("reset_first").value:
            self._call(self.cli_reset, Trigger.Request(), lambda r: self._spawn_initial())
        else:
            self._spawn_initial()

    def _spawn_initial(self) -> None:
        items = [(i, k) for i, k in self.schedule.initial()]
        if not items:
            self._initial_done(None, [])
            return
        self._spawn(items, self._initial_done)

    def _initial_done(self, _resp, _items) -> None:
        if self.get_parameter("unpause").value:
            # t0 is the sim time at which the crowd starts moving: the paused clock's next
            # tick (at publish_rate per wall second) says it exactly, whereas the last
            # one seen may be older, or not have come yet when the set-up was quick
            self._unpause_at_clock = True
        else:
            self.t0 = self.clock
            self._running(None)

    def _unpause(self, t: float) -> None:
        self._unpause_at_clock = False
        self.t0 = t
        self._call(self.cli_pause, SetBool.Request(data=False), self._running)

    def _running(self, _resp) -> None:
        self.state = "running"
        self.get_logger().info(f"scenario {self.scenario.name!r} running: {len(self.spawned)} "
                               f"walkers placed, {self.refused} refused")

    # ---------------------------------------------------------------- flows
    def _on_clock(self, msg: Clock) -> None:
        t = msg.clock.sec + 1e-9 * msg.clock.nanosec
        self.clock = t
        if self._unpause_at_clock:
            self._unpause(t)
        if self.state != "running":
            return
        if self.t0 is None:
            self.t0 = t
        elapsed = t - self.t0
        over = self.duration is not None and elapsed >= self.duration - 1e-9
        # at the end, every arrival up to the duration itself: elapsed = t - t0 may fall
        # short of it by a rounding (19.65 - 9.65 < 10), which lost the last arrival
        due = self.schedule.due(self.duration if over else elapsed)
        if due:
            self._spawn(due, None)
        if over:
            self._finish(t)

    def _finish(self, t: float) -> None:
        """The scenario's duration is over: no more arrivals (the crowd walks on)."""
        self.state = "finished"
        self.get_logger().info(
            f"scenario {self.scenario.name!r} finished: duration {self.duration:g} s reached "
            f"at sim time {t:.3f} s; flows stopped after {self.requested} walkers "
            "requested")

    def _spawn(self, items, then) -> None:
        """One spawn request with one parameter per (flow, count)."""
        req = SetParameters.Request()
        for i, k in items:
            m = ParameterMsg()
            m.name = f"{self.scenario.flows[i].name}"
            m.value.type = sv.P_STRING
            m.value.string_value = json.dumps(flow_item(self.scenario.flows[i], i, k))
            req.parameters.append(m)
            self.requested += k
        t = self.clock if self.clock is not None else math.nan
        self._in_flight += 1
        fut = self.cli_spawn.call_async(req)
        fut.add_done_callback(lambda f: self._spawned(f, items, t, then))

    def _spawned(self, fut, items, t: float, then) -> None:
        self._in_flight -= 1
        if fut.exception() is not None:
            self._fail(f"spawn: {fut.exception()}")
            return
        for (i, k), res in zip(items, fut.result().results):
            ids = sv.ids_from_reason(res.reason) if res.successful else []
            self.spawned += ids
            self.refused += k - len(ids)
            self.arrivals.append((t, i, k, len(ids)))
            if not res.successful or len(ids) < k:
                self.get_logger().warning(f"flow {self.scenario.flows[i].name!r}: "
                                          f"{k - len(ids)} of {k} walkers refused: {res.reason}")
        if then is not None:
            then(fut.result(), items)


def main(args=None) -> int:
    """``scenario_node --ros-args -p scenario_file:=config/lanes.yaml``: runs until
    stopped (exit code 0) or until the scenario fails (1); a scenario that cannot be
    loaded is one line and exit code 2. ``args`` None: this process's command line,
    and the process ends here."""
    return context.main("scenario_node", ScenarioNode, args,
                        refused=(ScenarioError, ValueError, OSError), run=_until_failed,
                        process=args is None)


def _until_failed(node: ScenarioNode, ros) -> int:
    return ros.spin(node, until=lambda: 1 if node.state == "failed" else None) or 0


if __name__ == "__main__":
    sys.exit(main())
