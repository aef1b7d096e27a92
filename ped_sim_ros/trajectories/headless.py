"""Trajectories straight from a core run (no ROS, no MCAP): ``FrameRecorder``.

    rec = FrameRecorder(run.sim, every=k)     # run: core.scenario_run.ScenarioRun (or a Simulation)
    run.advance(60)                           # frames are taken while it steps
    traj = rec.trajectories(world=scenario.world)

Attaching takes frame 0 at once (the state as it is, e.g. the initial crowd) and then
hooks ``Simulation.post_step`` (core/sim.py: called after every step) to take a frame
every ``every`` steps, so frame f is the state after f * every steps and the frame rate
is 1 / (every * dt). A frame holds, per live walker: its id (``state.id``), position
(``state.pos``) and heading; the heading is that of its velocity, or of its desired
direction when it stands (|v| < 1 cm/s), as the simulation node publishes it
(ros/engines.py, ``SocialForceEngine.snapshot``) so that a recording and a headless
run of one scenario give the same orientations. Walkers that arrive later appear from the frame after their
injection; removed walkers end. Periodic corridors: rows are stored as simulated
(wrapped), the table carries the period, the writers unwrap (table.py).
"""
from __future__ import annotations

import math

import numpy as np

from .table import MAX_ROWS, Trajectories, TrajectoryError

#: Speed below which a walker's heading is its desired direction (m/s), as the node's
#: engine (ros/engines.py: |v|^2 < 1e-4).
STANDING_SPEED = 0.01


class FrameRecorder:
    """Collects frames of a core ``Simulation`` every ``every`` steps (module docstring).
    ``max_rows`` bounds the memory (about 40 bytes a row)."""

    def __init__(self, sim, every: int = 1, max_rows: int = MAX_ROWS, attach: bool = True):
        sim = getattr(sim, "sim", sim)          # a ScenarioRun holds its Simulation
        if not hasattr(sim, "post_step") or not hasattr(sim, "state"):
            raise TrajectoryError(f"sim: expected a core Simulation or ScenarioRun, got "
                                  f"{type(sim).__name__}")
        if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or \
                not 1 <= every <= 1_000_000:
            raise TrajectoryError(f"every: expected an integer number of steps in "
                                  f"1..1000000, got {every!r}")
        if not (isinstance(max_rows, (int, np.integer)) and 0 < max_rows <= MAX_ROWS):
            raise TrajectoryError(f"max_rows: expected an integer in 1..{MAX_ROWS}, got "
                                  f"{max_rows!r}")
        self.sim = sim
        self.every = int(every)
        self.max_rows = int(max_rows)
        self.frame_rate = 1.0 / (self.every * sim.params.dt)
        self.t0 = float(sim.time)
        self.step0 = int(sim.steps)
        self._chunks: list[tuple] = []
        self.rows = 0
        self.dropped = 0      # rows left out for a non-finite position or velocity
        self.attached = False
        if attach:
            self.attach()

    def attach(self) -> None:
        """Take frame 0 now and a frame every ``every`` steps from here on."""
        if self.attached:
            return
        self.t0 = float(self.sim.time)
        self.step0 = int(self.sim.steps)
        self.capture(0)
        self.sim.post_step.append(self._on_step)
        self.attached = True

    def detach(self) -> None:
        if self.attached:
            self.sim.post_step.remove(self._on_step)
            self.attached = False

    def _on_step(self, sim) -> None:
        k = sim.steps - self.step0
        if k % self.every == 0:
            self.capture(k // self.every)

    def capture(self, frame: int) -> None:
        st = self.sim.state
        n = st.n
        if self.rows + n > self.max_rows:
            raise TrajectoryError(f"trajectories: more than max_rows = {self.max_rows} rows "
                                  f"at frame {frame} (record every k > {self.every} steps)")
        pos = st.pos.copy()
        vel = st.vel
        ids = st.id.copy()
        ok = np.isfinite(pos).all(axis=1) & np.isfinite(vel).all(axis=1)
        if not ok.all():   # a diverged walker: left out of the frame, counted
            self.dropped += int((~ok).sum())
        yaw = np.arctan2(vel[:, 1], vel[:, 0])
        slow = (vel * vel).sum(axis=1) < STANDING_SPEED ** 2
        if slow.any():
            e = self.sim.desired_directions()
            yaw[slow] = np.arctan2(e[slow, 1], e[slow, 0])
        self._chunks.append((np.full(int(ok.sum()), frame, np.int64), ids[ok], pos[ok],
                             yaw[ok]))
        self.rows += int(ok.sum())

    def trajectories(self, world=None, area=None, source: str = "headless run") -> Trajectories:
        """The frames so far as a table. Geometry: ``area`` (a Polygon) if given, else
        the walkable area of ``world`` (a scenario World), else of the simulation's own
        bounds and borders (geometry.py), from the recorded positions."""
        from . import geometry
        if self._chunks:
            frame, ids, pos, yaw = (np.concatenate(c) for c in zip(*self._chunks))
        else:
            frame = ids = np.zeros(0, np.int64)
            pos, yaw = np.zeros((0, 2)), np.zeros(0)
        sim = self.sim
        if area is None and len(pos):
            area = (geometry.area_of_world(world, pos) if world is not None
                    else geometry.area_of_sim(sim, pos))
        periodic = None
        if sim.periodic_x:
            periodic = (sim.bounds[0], sim.bounds[2] - sim.bounds[0])
        return Trajectories(frame=frame, id=ids, x=pos[:, 0], y=pos[:, 1], orientation=yaw,
                            frame_rate=self.frame_rate, t0=self.t0, area=area,
                            periodic_x=periodic, source=source,
                            notes={"dt": repr(sim.params.dt), "every": str(self.every),
                                   "dropped_nonfinite": str(self.dropped)})


def every_for(dt: float, frame_rate: float) -> int:
    """Steps between frames for a wanted frame rate (at least 1): round(1 / (rate dt))."""
    if not (math.isfinite(frame_rate) and frame_rate > 0):
        raise TrajectoryError(f"frame_rate: expected a number > 0, got {frame_rate!r}")
    return max(1, int(round(1.0 / (frame_rate * dt))))
