"""The ``flows`` section of a scenario: each flow's source, goals or direction, arrival
rule, initial walkers, arrival process and speed distribution, and the limits over all
flows (initial crowd, distinct destinations).

``read_flow`` returns the model's ``Flow``; sources and goals are read and checked
against the world by world_section.py.
"""
from __future__ import annotations

import math

import numpy as np

from ped_sim_ros.core.geometry import Area
from ped_sim_ros.core.params import SocialForceParams
from ped_sim_ros.core.spec import SpecError, kind_of, parse_numbers, show, show_number
from ped_sim_ros.scenario import limits
from ped_sim_ros.scenario.checks import Checker
from ped_sim_ros.scenario.limits import LimitError
from ped_sim_ros.scenario.model import DEFAULT_GOAL_RADIUS, Flow, World
from ped_sim_ros.scenario.world_section import check_place, probe_points, read_area

ON_ARRIVAL = ("remove", "next", "loop")
PROCESSES = ("poisson", "regular")
FLOW_KEYS = ("name", "source", "goals", "direction", "on_arrival", "initial", "rate",
             "process", "start", "stop", "speed", "goal_radius")
SPEED_KEYS = ("mean", "std", "min", "max")


def read_flow(c: Checker, raw, path: str, index: int, world: World,
          sf: SocialForceParams) -> Flow:
    f = c.mapping(raw, path, FLOW_KEYS, required=("source",))
    name = c.string(f.get("name", f"flow{index}"), f"{path}.name")
    source = read_area(c, f["source"], f"{path}.source")
    check_place(c, world, source, f"{path}.source")

    has_goals = f.get("goals") is not None
    has_dir = f.get("direction") is not None
    if has_goals == has_dir:
        c.fail(path, "expected exactly one of goals (a list of areas) or direction [dx, dy]",
               "both" if has_goals else "neither")
    goals: list[Area] = []
    direction = None
    if has_goals:
        g = f["goals"]
        if isinstance(g, dict):
            c.fail(f"{path}.goals", "expected a list of areas, e.g. [{rect: [...]}]",
                   f"a single mapping {show(g)} (put it in [ ])")
        if not isinstance(g, list) or not g:
            c.fail(f"{path}.goals", "expected a non-empty list of areas",
                   f"{kind_of(g)} {show(g)}")
        c.bounded(limits.check_count, f"{path}.goals", g, limits.MAX_DESTINATIONS, "goals")
        for k, graw in enumerate(g):
            gp = f"{path}.goals[{k}]"
            goal = read_area(c, graw, gp)
            check_place(c, world, goal, gp)
            prev = source if k == 0 else goals[-1]
            if goal == prev:
                c.fail(gp, f"expected a goal different from the {'source' if k == 0 else 'previous goal'}",
                       f"the same area {show(goal.to_dict())}")
            goals.append(goal)
    else:
        try:
            dx, dy = parse_numbers(f["direction"], 2, "", "[dx, dy]")
        except SpecError as e:
            c.spec(f"{path}.direction", e)
        norm = math.hypot(dx, dy)
        if norm == 0:
            c.fail(f"{path}.direction", "expected a non-zero vector [dx, dy]",
                   show(f["direction"]))
        direction = (dx / norm, dy / norm)

    on_arrival = c.string(f.get("on_arrival", "remove"), f"{path}.on_arrival", ON_ARRIVAL)
    initial = c.integer(f.get("initial", 0), f"{path}.initial", 0, limits.MAX_WALKERS)
    c.bounded(_check_density, f"{path}.initial", initial, world, source)
    rate = c.number(f.get("rate", 0.0), f"{path}.rate", 0.0, hi=limits.MAX_RATE)
    if initial == 0 and rate == 0:
        c.fail(path, "expected initial > 0 or rate > 0 (a flow that brings walkers)",
               "initial 0 and rate 0")
    process = c.string(f.get("process", "poisson"), f"{path}.process", PROCESSES)
    t_max = limits.MAX_STEPS * sf.dt
    start = c.number(f.get("start", 0.0), f"{path}.start", 0.0, hi=t_max)
    stop = f.get("stop")
    if stop is not None:
        stop = c.number(stop, f"{path}.stop", start, hi=t_max)
    speed = _speed(c, f.get("speed"), f"{path}.speed", sf)
    goal_radius = c.number(f.get("goal_radius", DEFAULT_GOAL_RADIUS), f"{path}.goal_radius",
                           0.0, hi=limits.MAX_GOAL_RADIUS)
    return Flow(name=name, source=source, goals=goals, direction=direction,
                on_arrival=on_arrival, initial=initial, rate=rate, process=process,
                start=start, stop=stop, speed=speed, goal_radius=goal_radius)


def _check_density(field: str, initial: int, world: World, source: Area) -> None:
    """Initial walkers fit into the free part of the source: at most MAX_DENSITY per m^2
    (at least one walker, e.g. on a point)."""
    if initial <= 1:
        return
    probe = probe_points(source)
    free = source.area * (float(np.mean(~world.blocked(probe))) if len(probe) else 0.0)
    room = max(1, int(limits.MAX_DENSITY * free))
    if initial > room:
        raise LimitError(field, f"expected at most {limits.MAX_DENSITY:g} walkers per m^2 of "
                         f"free source area ({free:.4g} m^2: {room} walkers)", str(initial))


def crowd_limits(c: Checker, flows: list) -> None:
    """Limits over all flows: the initial crowd and the distinct destinations."""
    total = sum(f.initial for f in flows)
    if total > limits.MAX_WALKERS:
        c.fail("flows", f"expected at most {limits.MAX_WALKERS} initial walkers in total (the "
               f"ROS node's max_walkers)", str(total))
    n = len(limits.destinations(flows))
    if n > limits.MAX_DESTINATIONS:
        c.fail("flows", f"expected at most {limits.MAX_DESTINATIONS} distinct destinations "
               f"(goals with their goal_radius, directions; the ROS node's max_destinations)",
               str(n))


def _speed(c: Checker, raw, path: str, sf: SocialForceParams) -> dict:
    s = c.mapping(raw, path, SPEED_KEYS)
    out = {}
    for k in SPEED_KEYS:
        if k in s:
            out[k] = c.number(s[k], f"{path}.{k}", 0.0, lo_open=(k in ("mean", "max")), hi=10.0)
    lo = out.get("min", sf.speed_min)
    hi = out.get("max", sf.speed_max)
    if lo > hi:
        c.fail(f"{path}.min" if "min" in out else f"{path}.max",
               f"expected speed min <= max ({show_number(lo)} > {show_number(hi)})",
               f"min {show_number(lo)}, max {show_number(hi)}")
    return out
