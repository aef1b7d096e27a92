"""When the simulation node steps and publishes: sim time against wall time.

A wall-clock timer steps the physics so that sim time follows ``real_time_factor`` x
wall time (0 = as fast as possible: one frame's worth of steps per executor turn, so
that other nodes, such as the scenario's flows, keep pace). A timer callback steps for
at most :data:`TICK_BUDGET_S` before it lets services run. When the node cannot keep
up it drops the backlog (no catch-up burst) and the achieved factor, measured over
:data:`RATE_WINDOW_S`, says so. Frames fall due every 1/``publish_rate`` s of sim
time, trail grids every 1/``trail_rate`` s; ``run_until`` pauses the node at a sim time
(``ped-sim run``'s duration).

Sim time: the simulation node is the source of ``/clock``, so none of its timers may
run on the ROS clock. With ``use_sim_time`` true that clock follows ``/clock``, which a
timer waiting on it would never see advance (the node would wait on itself); every
timer of the two nodes is therefore made with :func:`wall_clock` (the steady clock), and
``use_sim_time`` may be set at start or at run time without changing the pacing.
:data:`CLOCK_TOPIC` is absolute, as Gazebo's: a namespace moves every other name of the
nodes, not the clock that every ``use_sim_time`` node listens to.
"""
from __future__ import annotations

import math
import time

from rclpy.clock import Clock, ClockType

#: Default of the ``clock_topic`` parameter of both nodes: where rclpy's and rclcpp's
#: time sources listen with use_sim_time (absolute: a namespace does not move it).
CLOCK_TOPIC = "/clock"

#: A rtf > 0 run that falls this many wall seconds behind drops its backlog [P]: catching
#: up later would publish a burst of frames, which is worse for a robot stack than a gap.
MAX_BACKLOG_S = 0.25
#: Wall time one timer callback may spend stepping before it lets services run [P].
TICK_BUDGET_S = 0.05
#: Window over which the achieved real-time factor is measured, wall seconds [P].
RATE_WINDOW_S = 2.0


def wall_clock() -> Clock:
    """The clock of every timer of the simulation and scenario nodes: steady (it
    advances whatever ``use_sim_time`` says, and never jumps)."""
    return Clock(clock_type=ClockType.STEADY_TIME)


def checked_topic(node, name: str, parameter: str) -> str:
    """``name`` as ``node`` resolves it; a ValueError naming ``parameter`` if it is not a
    valid ROS topic name."""
    try:
        return node.resolve_topic_name(name)
    except Exception as e:  # rclpy raises its own InvalidTopicNameException / RCLError
        raise ValueError(f"{parameter}: expected a ROS topic name such as {CLOCK_TOPIC}, "
                         f"got {name!r} ({type(e).__name__})") from None


def timer_period(paused: bool, rtf: float, rate: float, dt: float) -> float:
    """The step timer's period, s: paused, /clock at ``rate`` per wall second; real
    time, a fraction of a step (at most 50 ms); as fast as possible, 0 (always ready)."""
    if paused:
        return 1.0 / rate
    if rtf > 0:
        return min(max(0.5 * min(dt, 1.0 / rate) / rtf, 1e-3), 0.05)
    return 0.0


def _eps(dt: float) -> float:
    """How close to a due time counts as on it, s (float sums of dt drift)."""
    return 1e-9 + 1e-3 * dt


class Pacing:
    """The timing of one node; ``sim_time()`` reads its sim time, which starts at ``t0``."""

    def __init__(self, sim_time, t0: float):
        self.sim_time = sim_time
        #: the timer's period must be set anew (a pacing parameter changed)
        self.retime_pending = False
        #: sim time at which the node pauses itself, or None
        self.run_until: float | None = None
        self._next_frame = t0
        self._next_trail = t0
        self.anchor()

    def anchor(self) -> None:
        """Count real time from now (start, pause, resume, a new factor)."""
        now = time.perf_counter()
        self._ref_wall, self._ref_sim = now, self.sim_time()
        self._win_wall, self._win_sim = now, self.sim_time()
        self.achieved_rtf = math.nan

    def catch_up(self, step, running, rtf: float, rate: float, dt: float) -> None:
        """Call ``step()`` while ``running()`` until sim time is where ``rtf`` x wall
        time puts it (rtf 0: one frame further), for at most TICK_BUDGET_S; then drop
        a backlog of more than MAX_BACKLOG_S."""
        now = time.perf_counter()
        deadline = now + TICK_BUDGET_S
        if rtf > 0:
            target = self._ref_sim + rtf * (now - self._ref_wall)
        else:
            target = self.sim_time() + max(1.0 / rate, dt)
        while self.sim_time() + 0.5 * dt <= target and time.perf_counter() < deadline \
                and running():
            step()
        if rtf > 0 and target - self.sim_time() > MAX_BACKLOG_S * rtf:
            self._ref_wall, self._ref_sim = time.perf_counter(), self.sim_time()

    def falling_behind(self, rtf: float) -> bool:
        """Measure the achieved factor once per window; True if it is under 90 % of a
        requested real-time factor."""
        now = time.perf_counter()
        if now - self._win_wall < RATE_WINDOW_S:
            return False
        self.achieved_rtf = (self.sim_time() - self._win_sim) / (now - self._win_wall)
        self._win_wall, self._win_sim = now, self.sim_time()
        return rtf > 0 and self.achieved_rtf < 0.9 * rtf

    def frame_due(self, t: float, dt: float, rate: float) -> bool:
        """Is a frame due at sim time ``t``? (Then the next one is 1/rate later, or
        1/rate from now if the rate was raised or is slower than dt.)"""
        eps = _eps(dt)
        if t < self._next_frame - eps:
            return False
        period = 1.0 / rate
        self._next_frame += period
        if self._next_frame <= t + eps:
            self._next_frame = t + period
        return True

    def trail_due(self, t: float, dt: float, rate: float) -> bool:
        """Is a trail grid due at sim time ``t``? (The next one at least half a period
        from now.)"""
        if t < self._next_trail - _eps(dt):
            return False
        self._next_trail = max(self._next_trail + 1.0 / rate, t + 0.5 / rate)
        return True

    def stop_due(self, t: float, dt: float) -> bool:
        """Has sim time reached ``run_until``? (Then it is cleared.)"""
        if self.run_until is None or t < self.run_until - _eps(dt):
            return False
        self.run_until = None
        return True
