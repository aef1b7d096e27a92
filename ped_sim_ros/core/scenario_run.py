"""A scenario (``ped_sim_ros.scenario``) turned into a ``sim.Simulation`` with its
destinations, routes and the walkers of its flows (``flows.FlowScheduler``): the
headless run of ``ped-sim run --headless``, the experiments and the tests. The ROS
scenario node does the same through the simulation node's services."""
from __future__ import annotations

import numpy as np

from . import spawning
from .flows import FlowScheduler
from .sim import Simulation
from .spawning import SpawnError, SpawnSpec


class ScenarioRun:
    """A scenario turned into a Simulation with its destinations, routes and schedule.

    ``inject(i, k)`` places k walkers of flow i in its source area (walkable points, at
    least 0.4 m apart where space allows); ``advance(seconds)`` steps the physics and
    injects scheduled arrivals. The ROS scenario node does the same through services.
    ``max_walkers``: arrivals beyond this many live walkers are refused (counted in
    ``refused``), as the ROS node's max_walkers does; None = no cap.
    """

    def __init__(self, scenario, seed: int | None = None, parallel: bool = True,
                 max_walkers: int | None = None):
        self.scenario = scenario
        self.max_walkers = max_walkers
        w = scenario.world
        self.seed = scenario.seed if seed is None else int(seed)
        self.sim = Simulation(w.bounds, walls=w.walls, obstacles=w.obstacles,
                              occupancy=w.map, periodic_x=w.periodic_x,
                              params=scenario.social_force, seed=self.seed,
                              parallel=parallel)
        self.flow_routes = []
        for f in scenario.flows:
            if f.direction is not None:
                dests = [self.sim.add_destination(direction=f.direction)]
            else:
                dests = [self.sim.add_destination(area=g, radius=f.goal_radius)
                         for g in f.goals]
            # scenario "next" = stay at the last goal once reached
            on = {"next": "stop"}.get(f.on_arrival, f.on_arrival)
            self.flow_routes.append(self.sim.add_route(dests, on))
        self.schedule = FlowScheduler(scenario.flows, self.seed)
        self.refused = 0
        for i, k in self.schedule.initial():
            self.inject(i, k)

    def inject(self, i: int, k: int) -> np.ndarray:
        """Place up to k walkers of flow i in its source area with the placement of the
        node's spawn service (core/spawning.py: walkable, spaced; the flow's route was
        made once, above); their ids. Unlike the node, walkers that cannot reach the
        goal are not left out. Those that find no walkable free spot count as refused."""
        f = self.scenario.flows[i]
        if self.max_walkers is not None and self.sim.state.n + k > self.max_walkers:
            room = max(0, self.max_walkers - self.sim.state.n)
            self.refused += k - room
            k = room
            if k == 0:
                return np.zeros(0, np.int64)
        spec = SpawnSpec(label=f.name, source=f.source, count=k, speed=f.speed, flow=i)
        try:
            xy = spawning.positions(self.sim, spec, clearance=spawning.FLOW_CLEARANCE)
        except SpawnError:  # not one free spot
            xy = np.zeros((0, 2))
        self.refused += k - len(xy)
        return spawning.add(self.sim, spec, xy, self.flow_routes[i])

    def advance(self, seconds: float) -> None:
        """Advance by ``seconds`` rounded to whole integration steps."""
        self.advance_steps(int(round(seconds / self.sim.params.dt)))

    def advance_steps(self, steps: int) -> None:
        for _ in range(int(steps)):
            self.sim.step(1)
            for i, k in self.schedule.due(self.sim.time):
                self.inject(i, k)
