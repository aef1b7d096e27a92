"""Social-navigation metrics of a robot in a crowd, accumulated from per-step samples.

One accumulator, ``SocNavMeter``, is fed ``SocNavSample``s (time, robot pose and world
velocity, the crowd's positions, velocities and ids): the live node adds one per
published frame, an offline evaluator adds the same samples read from a recording
(robot odometry + crowd cloud), so both report the same numbers. Memory is O(1) in the
number of samples (plus the set of walkers in contact and a bounded event log).

Sources of the definitions (read, not copied):
[HuNav] Pérez-Higueras et al., HuNavSim, ``hunav_evaluator`` (robotics-upo/hunav_sim,
        hunav_evaluator/README.md and hunav_metrics.py), which takes its metrics from
        [PH18] Pérez-Higueras, Caballero, Merino, "Teaching Robot Navigation Behaviors to
        Optimal RRT Planners", Int. J. Soc. Robotics 10 (2018), from [SEAN] Tsoi et al.,
        "SEAN 2.0", IEEE RA-L 7(4) (2022), and from [SNB] Biswas et al., "SocNavBench",
        ACM THRI (2022).
[Hall]  Hall's proxemic zones as [HuNav] uses them: intimate < 0.45 m, personal < 1.2 m.

Metrics (``summary()`` keys; None where a metric is undefined, never NaN):
  min_distance_m     [HuNav minimum_distance_to_people, PH18]: min over samples and
                     pedestrians of |x_r - x_p| - R, the distance from the robot's
                     footprint (radius R) to a pedestrian's centre.
  time_intimate_s    [HuNav intimate_space_intrusions, PH18]: time during which that
  time_personal_s    distance to the closest pedestrian is < 0.45 m (< 1.2 m). HuNav
                     reports percentages of samples and a personal *band* [0.45, 1.2);
                     here durations (sample k holds until sample k+1) and the personal
                     time includes the intimate time (the band is the difference);
                     ``*_fraction`` are the shares of the duration.
  contacts           [SEAN robot_on_person/person_on_robot collisions]: contact events,
                     a walker's body disc (radius ``body_radius``) overlapping the robot
                     footprint, |x_r - x_p| < R + body_radius (``contacts.footprint_
                     overlaps``; HuNav allows a 0.02 m margin, we count overlap only).
                     Counted once per event: a walker counts again only after it was
                     out of contact in a sample in between. Not split by who ran into
                     whom: our walkers cannot step into a footprint (contacts.py), so
                     every contact is the robot's.
  path_length_m      [PH18, SEAN]: sum of |x_r^{k+1} - x_r^k|.
  goal_reached,      [SEAN completed, PH18 time to reach the goal]: first sample with
  time_to_goal_s     |x_r - goal| <= goal_radius, and its time since the first sample.
  final_goal_distance_m, min_goal_distance_m  [SEAN]
  mean_speed_mps,    [SNB avg speed, HuNav avg_robot_linear_speed]: mean over samples of
  max_speed_mps      |v_r| (world-frame velocity), and its maximum.
  path_irregularity_rad_per_m  [SNB path_irregularity, after Guzzi et al., ICRA 2013]:
                     "the amount of unnecessary turning per unit path length": total
                     rotation sum |wrap(yaw^{k+1} - yaw^k)| minus the rotation the most
                     direct path needs (one turn at the start from yaw^0 to the bearing
                     of the goal, or of the last position without a goal), divided by
                     the path length; clamped at 0, None for a path shorter than 1 mm.
                     (SocNavBench's code computes a different angle; we follow the
                     definition its docstring and paper give.)
  social_force_mean, [HuNav social_force_on_agents]: per sample, the sum over
  social_force_max   pedestrians of |w f_robot|, the repulsion the crowd model applies
                     to each pedestrian from the robot (the robot term of
                     forces._forces_range: Eq5-Eq7 with the robot's velocity as the
                     step, b_eff = max(b - R, 0), weighted by the [HM95] perception
                     factor w); mean over samples and the maximum, m/s^2. The
                     perception weight uses each pedestrian's direction of motion as
                     e_a (a recording holds no desired directions; at rest e_a = 0).

Text form: ``metric_text`` / ``metric_value`` turn a summary value into the text of a
diagnostic_msgs/KeyValue and back, for the node's ``<robot>/social_metrics``
(ros/robot_msgs.py) and for ``ped-sim evaluate`` reading it from a recording
(trajectories/socnav_eval.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from .contacts import BODY_RADIUS, footprint_overlaps
from .forces import robot_force, view_weight

INTIMATE = 0.45   # m [Hall, HuNav]
PERSONAL = 1.2    # m [Hall, HuNav]
#: the event log keeps at most this many contacts (the count is exact regardless)
MAX_EVENTS = 10_000


@dataclass(frozen=True)
class RobotForce:
    """The constants of the crowd model's robot term (forces._forces_range)."""

    V0: float = 2.1           # m^2/s^2, Simulation.robot_V0
    sigma: float = 0.3        # m
    step_time: float = 2.0    # s
    cutoff: float = 2.0       # m, b_c
    cos_phi: float = math.cos(math.radians(100.0))
    c: float = 0.5

    @classmethod
    def from_params(cls, params, V0_robot: float | None = None) -> "RobotForce":
        """From a SocialForceParams (and Simulation.robot_V0, default params.V0)."""
        return cls(float(params.V0 if V0_robot is None else V0_robot), float(params.sigma),
                   float(params.step_time), float(params.cutoff), float(params.cos_phi),
                   float(params.c))


@njit(cache=True)
def robot_force_on_walkers(pos, vel, n, rx0, ry0, rvx, rvy, radius, V0, sigma, step_time,
                           b_cut, cos_phi, c, out):
    """out[i] = w f_{i,robot}: the robot term of the crowd kernel for walker i, with the
    walker's direction of motion as e_a (zero at rest)."""
    sx = rvx * step_time
    sy = rvy * step_time
    for i in range(n):
        out[i, 0] = 0.0
        out[i, 1] = 0.0
        fx, fy = robot_force(pos[i, 0] - rx0, pos[i, 1] - ry0, sx, sy, radius, V0, sigma,
                             b_cut)
        if fx == 0.0 and fy == 0.0:
            continue
        sp = math.sqrt(vel[i, 0] ** 2 + vel[i, 1] ** 2)
        ex = vel[i, 0] / sp if sp > 1e-9 else 0.0
        ey = vel[i, 1] / sp if sp > 1e-9 else 0.0
        w = view_weight(ex, ey, fx, fy, cos_phi, c)
        out[i, 0] = w * fx
        out[i, 1] = w * fy


@dataclass
class SocNavSample:
    """One instant: robot pose (x, y, yaw) and world-frame velocity (vx, vy); the crowd's
    positions (N, 2), velocities (N, 2) and stable ids (N,) (rows if None)."""

    t: float
    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    positions: np.ndarray
    velocities: np.ndarray | None = None
    ids: np.ndarray | None = None

    @classmethod
    def from_body_twist(cls, t, x, y, yaw, v_forward, v_left, positions, velocities=None,
                        ids=None) -> "SocNavSample":
        """From an Odometry-style twist in the robot's base frame."""
        c, s = math.cos(yaw), math.sin(yaw)
        return cls(t, x, y, yaw, c * v_forward - s * v_left, s * v_forward + c * v_left,
                   positions, velocities, ids)


class Contact(NamedTuple):
    t: float
    walker_id: int
    distance_m: float       # centre distance when the event began


class SocNavMeter:
    """Accumulates the metrics of the module docstring; ``add(sample)``, ``summary()``."""

    def __init__(self, robot_radius: float, body_radius: float = BODY_RADIUS, goal=None,
                 goal_radius: float = 0.5, force: RobotForce | None = None):
        for name, v, lo, hi in (("robot_radius", robot_radius, 0.0, 10.0),
                                ("body_radius", body_radius, 0.0, 5.0),
                                ("goal_radius", goal_radius, 0.0, 1e3)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo < v <= hi):
                raise ValueError(f"socnav.{name}: expected {lo} < value <= {hi}, got {v!r}")
        self.R = float(robot_radius)
        self.body = float(body_radius)
        if goal is not None:
            g = np.asarray(goal, float).reshape(-1)
            if g.shape != (2,) or not np.all(np.isfinite(g)):
                raise ValueError(f"socnav.goal: expected two finite numbers (x, y), got {goal!r}")
            goal = (float(g[0]), float(g[1]))
        self.goal = goal
        self.goal_radius = float(goal_radius)
        self.force = force if force is not None else RobotForce()
        self.n = 0
        self.events: list[Contact] = []
        self.contacts = 0
        self._in_contact: set[int] = set()
        self._t0 = self._t = 0.0
        self._x = self._y = self._yaw = 0.0
        self._x0 = self._y0 = self._yaw0 = 0.0
        self._near = (False, False)          # (intimate, personal) of the last sample
        self.time_intimate = 0.0
        self.time_personal = 0.0
        self.min_distance = math.inf
        self.path_length = 0.0
        self.rotation = 0.0
        self.speed_sum = 0.0
        self.speed_max = 0.0
        self.force_sum = 0.0
        self.force_max = 0.0
        self.time_to_goal = None
        self.min_goal_distance = math.inf
        self.goal_distance = math.inf
        self._fbuf = np.zeros((0, 2))

    def add(self, s: SocNavSample) -> list[Contact]:
        """Account one sample (times non-decreasing); returns the contacts it began."""
        vals = (s.t, s.x, s.y, s.yaw, s.vx, s.vy)
        if not all(math.isfinite(float(v)) for v in vals):
            raise ValueError(f"socnav sample: t, x, y, yaw, vx, vy: expected finite numbers, "
                             f"got {vals!r}")
        t = float(s.t)
        if self.n and t < self._t:
            raise ValueError(f"socnav sample: t: expected >= the previous sample's time "
                             f"{self._t}, got {t}")
        pos = np.ascontiguousarray(np.asarray(s.positions, np.float64).reshape(-1, 2))
        vel = np.zeros_like(pos) if s.velocities is None else \
            np.ascontiguousarray(np.asarray(s.velocities, np.float64).reshape(-1, 2))
        ids = np.arange(len(pos)) if s.ids is None else np.asarray(s.ids).reshape(-1)
        if vel.shape != pos.shape or ids.shape != (len(pos),):
            raise ValueError(f"socnav sample: positions {pos.shape}, velocities {vel.shape}, "
                             f"ids {ids.shape}: expected N rows each")
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
            raise ValueError("socnav sample: positions, velocities: expected finite numbers")
        x, y, yaw = float(s.x), float(s.y), float(s.yaw)
        vx, vy = float(s.vx), float(s.vy)
        if self.n == 0:
            self._t0 = t
            self._x0, self._y0, self._yaw0 = x, y, yaw
        else:
            dt = t - self._t
            self.time_intimate += dt * self._near[0]
            self.time_personal += dt * self._near[1]
            self.path_length += math.hypot(x - self._x, y - self._y)
            d = (yaw - self._yaw + math.pi) % (2.0 * math.pi) - math.pi
            self.rotation += abs(d)
        # proxemics: footprint edge to the closest pedestrian's centre
        near = (False, False)
        if len(pos):
            dc = np.hypot(pos[:, 0] - x, pos[:, 1] - y)
            dmin = float(dc.min()) - self.R
            self.min_distance = min(self.min_distance, dmin)
            near = (dmin < INTIMATE, dmin < PERSONAL)
        self._near = near
        # contacts: once per event
        rows = footprint_overlaps((x, y), self.R, pos, self.body)
        now = {int(i) for i in ids[rows]}
        began = []
        for r in rows:
            wid = int(ids[r])
            if wid not in self._in_contact:
                ev = Contact(t, wid, float(math.hypot(pos[r, 0] - x, pos[r, 1] - y)))
                began.append(ev)
                if len(self.events) < MAX_EVENTS:
                    self.events.append(ev)
        self.contacts += len(began)
        self._in_contact = now
        # speed
        sp = math.hypot(vx, vy)
        self.speed_sum += sp
        self.speed_max = max(self.speed_max, sp)
        # goal
        if self.goal is not None:
            gd = math.hypot(x - self.goal[0], y - self.goal[1])
            self.goal_distance = gd
            self.min_goal_distance = min(self.min_goal_distance, gd)
            if self.time_to_goal is None and gd <= self.goal_radius:
                self.time_to_goal = t - self._t0
        # social force of the robot on the crowd
        f = self.robot_force(x, y, vx, vy, pos, vel)
        total = float(np.hypot(f[:, 0], f[:, 1]).sum()) if len(f) else 0.0
        self.force_sum += total
        self.force_max = max(self.force_max, total)
        self._t, self._x, self._y, self._yaw = t, x, y, yaw
        self.n += 1
        return began

    def robot_force(self, x, y, vx, vy, pos, vel) -> np.ndarray:
        """(N, 2) accelerations the crowd model applies to each walker from the robot."""
        if len(self._fbuf) < len(pos):
            self._fbuf = np.zeros((max(len(pos), 2 * len(self._fbuf)), 2))
        out = self._fbuf[: len(pos)]
        fm = self.force
        robot_force_on_walkers(pos, vel, len(pos), x, y, vx, vy, self.R, fm.V0, fm.sigma,
                               fm.step_time, fm.cutoff, fm.cos_phi, fm.c, out)
        return out

    def summary(self) -> dict:
        n = self.n
        dur = self._t - self._t0 if n else 0.0
        irr = None
        if n and self.path_length > 1e-3:
            tx, ty = self.goal if self.goal is not None else (self._x, self._y)
            if math.hypot(tx - self._x0, ty - self._y0) > 0.0:
                bearing = math.atan2(ty - self._y0, tx - self._x0)
                need = abs((bearing - self._yaw0 + math.pi) % (2.0 * math.pi) - math.pi)
            else:
                need = 0.0
            irr = max(self.rotation - need, 0.0) / self.path_length
        fin = lambda v: None if not math.isfinite(v) else v
        return {
            "samples": n,
            "duration_s": dur,
            "min_distance_m": fin(self.min_distance),
            "time_intimate_s": self.time_intimate,
            "time_personal_s": self.time_personal,
            "intimate_fraction": self.time_intimate / dur if dur > 0 else None,
            "personal_fraction": self.time_personal / dur if dur > 0 else None,
            "contacts": self.contacts,
            "path_length_m": self.path_length,
            "goal_reached": None if self.goal is None else self.time_to_goal is not None,
            "time_to_goal_s": self.time_to_goal,
            "final_goal_distance_m": fin(self.goal_distance) if self.goal is not None else None,
            "min_goal_distance_m": fin(self.min_goal_distance) if self.goal is not None else None,
            "mean_speed_mps": self.speed_sum / n if n else None,
            "max_speed_mps": self.speed_max if n else None,
            "path_irregularity_rad_per_m": irr,
            "social_force_mean": self.force_sum / n if n else None,
            "social_force_max": self.force_max if n else None,
        }


# --------------------------------------------------------------------------- text form
def metric_text(v) -> str:
    """A value of ``summary()`` (or of the settings beside it) as the text of a
    diagnostic_msgs/KeyValue: None -> ``none``, booleans ``true`` / ``false``, floats
    in ``repr`` (so they read back exactly), anything else ``str``."""
    if v is None:
        return "none"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def metric_value(text: str):
    """The value of :func:`metric_text`'s ``text`` again: None (``none``, or empty),
    a boolean, an int, a float, else the text itself."""
    if text in ("none", ""):
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text
