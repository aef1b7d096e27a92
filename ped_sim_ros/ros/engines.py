"""The two models the simulation node runs, behind one interface, and building them.

* :class:`SocialForceEngine`: the social force model of the core (core/sim.py,
  Eq1-Eq9), with a trail field (core/trail.py) when ``trail.enabled``;
* :class:`LatticeEngine`: the simplified active walker model (core/lattice.py,
  Fig. 5), one lattice step per ``lattice.step_time`` s of sim time.

Both have ``kind``, ``time``, ``dt``, ``n``, ``step()``, ``snapshot()`` (ids, positions,
velocities, flows, headings and the ids of walkers dropped for a non-finite state; in
ascending id, whatever the order of the state's rows, so that a subscriber can track
walkers by index) and ``drain_removed()``. :func:`build_simulation` and
:func:`attach_trail` make the social force side from a world and the model's
parameters.
"""
from __future__ import annotations

import numpy as np

from ..core.lattice import LatticeModel
from ..core.params import SocialForceParams, TrailParams
from ..core.sim import Simulation
from ..core.trail import TrailField

MODELS = ("social_force", "active_walker")


class SocialForceEngine:
    """The social force model of the core, optionally with a trail field."""

    kind = "social_force"

    def __init__(self, sim: Simulation, parallel_min: int = 2000):
        self.sim = sim
        self.parallel_min = int(parallel_min)

    @property
    def time(self) -> float:
        return self.sim.time

    @property
    def dt(self) -> float:
        return self.sim.params.dt

    def step(self) -> None:
        # numba's parallel kernel pays a fork/join per step: below a few thousand
        # walkers (and on a busy machine) one thread is faster (docs/ros_interface.md)
        self.sim.parallel = self.sim.state.n >= self.parallel_min
        self.sim.step(1)

    def snapshot(self):
        st = self.sim.state
        pos, vel = st.pos, st.vel
        bad = ~(np.isfinite(pos).all(axis=1) & np.isfinite(vel).all(axis=1))
        lost = np.zeros(0, np.int64)
        if bad.any():
            lost = self.sim.remove_walkers(st.id[bad])
            pos, vel = st.pos, st.vel
        yaw = np.arctan2(vel[:, 1], vel[:, 0])
        slow = (vel * vel).sum(axis=1) < 1e-4
        if slow.any():  # standing walkers face where they want to go, not east
            e = self.sim.desired_directions()
            yaw[slow] = np.arctan2(e[slow, 1], e[slow, 0])
        order = id_order(st.id)
        if order is None:
            return st.id.copy(), pos.copy(), vel.copy(), st.flow.copy(), yaw, lost
        return (np.take(st.id, order), np.take(pos, order, axis=0),
                np.take(vel, order, axis=0), np.take(st.flow, order), np.take(yaw, order),
                lost)

    def drain_removed(self) -> np.ndarray:
        return self.sim.drain_removed()

    @property
    def n(self) -> int:
        return self.sim.state.n


def id_order(ids: np.ndarray) -> np.ndarray | None:
    """The permutation that sorts ``ids`` (unique), or None if they are ascending.

    A state whose rows are in id order but for the few a removal moved (the last row
    fills the gap) is sorted by timsort in O(n) (0.2 ms for 100,000 ids); one in another
    order (the core may sort its rows by cell) by quicksort (3.5 ms), and the gathers
    then cost about as much again (np.take: 5 ms for 100,000 positions; fancy indexing
    was 2-3 x slower)."""
    if len(ids) < 2:
        return None
    down = int(np.count_nonzero(ids[1:] < ids[:-1]))
    if down == 0:
        return None
    return np.argsort(ids, kind="stable" if down * 64 < len(ids) else "quicksort")


class LatticeEngine:
    """The simplified active walker model (core.lattice), one lattice step per
    ``step_time`` s of sim time. Walkers have ids 0..N-1 and never leave."""

    kind = "active_walker"

    def __init__(self, params, step_time: float, t0: float):
        self.model = LatticeModel(params)
        self.dt = float(step_time)
        self.time = float(t0)
        self._xy = self.model.positions_xy()
        self._vel = np.zeros_like(self._xy)

    def step(self) -> None:
        self.model.step(1)
        xy = self.model.positions_xy()
        d = xy - self._xy
        if self.model.params.boundary == "periodic":  # a wrap is a one-site step back
            w, h = self.model.extent
            d[:, 0] -= w * np.round(d[:, 0] / w)
            d[:, 1] -= h * np.round(d[:, 1] / h)
        self._vel = d / self.dt
        self._xy = xy
        self.time += self.dt

    def snapshot(self):
        n = len(self._xy)
        return (np.arange(n, dtype=np.int64), self._xy.copy(), self._vel.copy(),
                np.zeros(n, np.int64), self.model.headings_rad(), np.zeros(0, np.int64))

    def drain_removed(self) -> np.ndarray:
        return np.zeros(0, np.int64)

    @property
    def n(self) -> int:
        return len(self._xy)


def build_simulation(world, params: SocialForceParams, seed: int, robot_V0: float,
                     t0: float) -> Simulation:
    """An empty Simulation of ``world`` (ros/world.py) at sim time ``t0``."""
    sim = Simulation(world.bounds, walls=world.walls, obstacles=world.obstacles,
                     occupancy=world.occupancy, periodic_x=world.periodic_x, params=params,
                     seed=seed)
    sim.time = float(t0)
    sim.robot_V0 = float(robot_V0)
    return sim


def attach_trail(sim: Simulation, trail: TrailField | None, params: TrailParams,
                 regrid: bool = False) -> TrailField | None:
    """The trail field of ``sim`` for ``params``: None when trails are off; the
    existing field with the new parameters (set_params keeps the trails unless the
    resolution changes); with ``regrid`` (new bounds) a fresh, empty one."""
    if trail is not None and (regrid or not params.enabled):
        trail.detach(sim)
        trail = None
    if not params.enabled:
        return None
    if trail is None:
        return TrailField.for_sim(sim, params)
    trail.set_params(params)
    return trail


def check_trail(params: TrailParams, world) -> None:
    """Raise ValueError if a trail field of ``params`` cannot cover ``world`` (its grid
    must fit a periodic width)."""
    TrailField(params, world.bounds, periodic_x=world.periodic_x)


def build_lattice(params, t0: float) -> LatticeEngine:
    """The lattice engine of core.lattice_params.LatticeParams ``params`` at sim time ``t0``."""
    return LatticeEngine(params, params.step_time, t0)
