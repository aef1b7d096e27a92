"""The scenes the experiments run on: bundled scenarios as dicts to vary, the geometry
of each experiment (resized corridors, doors of any width, exits, crossings), and one
seeded, single-threaded run of a scene.

A scene is a scenario dict in the YAML format of docs/scenario_format.md, validated by
the scenario loader when it is built (``build``); the fundamental diagram's corridor,
which starts on a lattice, is built on the core directly (``fd_corridor``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from ped_sim_ros.core.params import SocialForceParams
from ped_sim_ros.core.scenario_run import ScenarioRun
from ped_sim_ros.core.sim import Simulation
from ped_sim_ros.scenario import bundled, scenario_from_dict


def scenario_dict(name: str) -> dict:
    """The bundled scenario ``name`` (lanes, door, crossing) as a plain dict to vary."""
    return yaml.safe_load(Path(bundled(name)).read_text(encoding="utf-8"))


def build(data: dict, params: SocialForceParams | None = None):
    """Validated Scenario from ``data``; ``params`` (if given) replaces its social_force."""
    sc = scenario_from_dict(data, source=f"<experiment {data.get('name', '?')}>")
    if params is not None:
        sc.social_force = params
    return sc


def scenario_params(name: str) -> SocialForceParams:
    """The social force parameters the bundled scenario ``name`` names."""
    return build(scenario_dict(name)).social_force


def run_scene(data: dict, params: SocialForceParams, seed: int) -> ScenarioRun:
    """A seeded run of the scene on one thread (runs go side by side in processes)."""
    return ScenarioRun(build(data, params), seed=seed, parallel=False)


# --------------------------------------------------------------------------- lanes
def lanes_data(n_each: int | None = None, width: float | None = None,
               length: float | None = None) -> dict:
    """config/lanes.yaml (periodic corridor 50 x 10 m, 75 + 75 walkers), resized."""
    d = scenario_dict("lanes")
    x0, y0, x1, y1 = d["world"]["bounds"]
    L = x1 - x0 if length is None else float(length)
    W = y1 - y0 if width is None else float(width)
    d["world"]["bounds"] = [0, 0, L, W]
    d["world"]["walls"] = [[[0, 0], [L, 0]], [[0, W], [L, W]]]
    for f in d["flows"]:
        f["source"] = {"rect": [0, 0.3, L, W - 0.3]}
        if n_each is not None:
            f["initial"] = int(n_each)
    return d


# --------------------------------------------------------------------------- door
def door_data(width: float = 1.0, n_each: int | None = None) -> dict:
    """config/door.yaml with a door of ``width`` m centred in the partition at x = 10."""
    d = scenario_dict("door")
    x0, y0, x1, y1 = d["world"]["bounds"]
    xm, ym = 10.0, 0.5 * (y0 + y1)
    d["world"]["walls"][1] = [[xm, y0], [xm, ym - width / 2]]
    d["world"]["walls"][2] = [[xm, ym + width / 2], [xm, y1]]
    if n_each is not None:
        for f in d["flows"]:
            f["initial"] = int(n_each)
    return d


# --------------------------------------------------------------------------- fundamental
def fd_corridor(params: SocialForceParams, seed: int, density: float,
                length: float = 30.0, width: float = 5.0) -> Simulation:
    """Unidirectional periodic corridor (``length`` x ``width`` m, walls along both
    sides) at global density ``density``; walkers start on a jittered lattice moving
    east at their desired speeds. One thread."""
    n = int(round(density * length * width))
    sim = Simulation((0, 0, length, width), walls=[[[0, 0], [length, 0]],
                                                   [[0, width], [length, width]]],
                     periodic_x=True, params=params, seed=seed, parallel=False)
    route = sim.add_route([sim.add_destination(direction=(1, 0))])
    rng = np.random.default_rng([seed, 11])
    ny = max(1, int(round(math.sqrt(n * (width - 0.4) / length))))
    nx = int(math.ceil(n / ny))
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * length / nx,
                         0.2 + (np.arange(ny) + 0.5) * (width - 0.4) / ny)
    xy = np.column_stack([gx.ravel(), gy.ravel()])[:n]
    xy += rng.uniform(-0.05, 0.05, xy.shape)
    v0 = sim.sample_speeds(n)
    sim.add_walkers(xy, route, flow=0, v0=v0, vel=np.column_stack([v0, np.zeros(n)]))
    return sim


# --------------------------------------------------------------------------- bottleneck
def bottleneck_data(width: float, n: int = 150, room: float = 10.0,
                    corridor: float = 2.0) -> dict:
    """A ``room`` x ``room`` m room whose right wall has a centred exit of ``width`` m
    into a corridor ``corridor`` m long; walkers start in the room and are removed 3 m
    past the corridor end."""
    R, L = float(room), float(corridor)
    ym = R / 2
    lo, hi = ym - width / 2, ym + width / 2
    return {"name": "bottleneck", "duration": 120,
            "world": {"bounds": [0, 0, R + L + 4, R],
                      "walls": [[[R, lo], [R, 0], [0, 0], [0, R], [R, R], [R, hi]],
                                [[R, lo], [R + L, lo]], [[R, hi], [R + L, hi]]]},
            "flows": [{"name": "out", "source": {"rect": [0.4, 0.4, R - 0.6, R - 0.4]},
                       "goals": [{"rect": [R + L + 3, 0, R + L + 4, R]}],
                       "on_arrival": "remove", "initial": int(n)}]}


# --------------------------------------------------------------------------- crossing
def crossing_data(width: float = 4.0, size: float = 40.0, rate: float | None = None,
                  flows=None) -> dict:
    """config/crossing.yaml (two 4 m corridors crossing in a 40 x 40 m world) or, with
    another ``width``/``size``, the same plus-shaped crossing rebuilt; ``rate`` walkers/s
    per flow; ``flows``: keep only these flow names (the two-flow control)."""
    d = scenario_dict("crossing")
    if width != 4.0 or size != 40.0:
        S, h = float(size), float(width) / 2
        c = S / 2
        a, b = c - h, c + h
        d["world"] = {"bounds": [0, 0, S, S],
                      "walls": [[[0, a], [a, a], [a, 0]], [[b, 0], [b, a], [S, a]],
                                [[S, b], [b, b], [b, S]], [[a, S], [a, b], [0, b]]]}
        m = 0.5
        src = {"east": [m, a + m, 3, b - m], "west": [S - 3, a + m, S - m, b - m],
               "north": [a + m, m, b - m, 3], "south": [a + m, S - 3, b - m, S - m]}
        goal = {"east": [S - 2.5, a + 0.2, S, b - 0.2], "west": [0, a + 0.2, 2.5, b - 0.2],
                "north": [a + 0.2, S - 2.5, b - 0.2, S],
                "south": [a + 0.2, 0, b - 0.2, 2.5]}
        for f in d["flows"]:
            f["source"] = {"rect": src[f["name"]]}
            f["goals"] = [{"rect": goal[f["name"]]}]
    if rate is not None:
        for f in d["flows"]:
            f["rate"] = float(rate)
    if flows is not None:
        d["flows"] = [f for f in d["flows"] if f["name"] in flows]
    return d


def crossing_geometry(d: dict):
    """Centre and half width of the crossing square of a ``crossing_data`` scene."""
    x0, y0, x1, y1 = d["world"]["bounds"]
    c = (0.5 * (x0 + x1), 0.5 * (y0 + y1))
    h = c[1] - d["world"]["walls"][0][0][1]   # first corner wall starts at y = c - h
    return c, h
