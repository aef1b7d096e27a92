"""The simulation node's health on ``/diagnostics`` (diagnostic_msgs/DiagnosticArray).

``/diagnostics`` is absolute, whatever the node's namespace: it is where the
diagnostic aggregator, ``rqt_runtime_monitor`` and Nav2's nodes publish and read. Once
per wall second (a steady timer: with ``use_sim_time`` as without) one DiagnosticStatus
named ``<node>: simulation`` (the node's full name, as diagnostic_updater names its
tasks) says how the simulation is doing:

* level OK, or WARN while it cannot keep up with ``real_time_factor`` or when walkers
  were lost since the last status (past the world's bounds, or with a state that was
  not finite);
* values: walkers, sim time, paused, the requested and the achieved real-time factor
  (sim seconds over wall seconds since the last status), the mean and largest step and
  frame (encode and publish) times since then, walkers removed at the world's bounds
  (more than 5 m outside, core.sim) and with a non-finite state, walkers spawned,
  requests refused (spawn, spawn_walker, remove, set_map and parameter changes).

Walkers removed at the bounds are also logged, throttled: the first loss at once,
then at most one line per :data:`LOG_EVERY_S` with the number since the last line.
"""
from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

#: Topic of the statuses (absolute: the ROS convention, not moved by a namespace).
TOPIC = "/diagnostics"
#: Wall seconds between two statuses (diagnostic_updater's default period).
PERIOD_S = 1.0
#: Wall seconds between two log lines about walkers removed at the bounds.
LOG_EVERY_S = 10.0
#: An achieved real-time factor below this share of the requested one is a warning
#: (the pacing's own "cannot keep up" threshold, ros/pacing.py).
BEHIND = 0.9


class Health:
    """Counters of a node between two statuses: ``status(...)`` builds the next
    DiagnosticArray. ``name``: the status name; ``logger``: the node's logger."""

    def __init__(self, name: str, logger, hardware_id: str = "ped_sim_ros"):
        self.name = name
        self.hardware_id = hardware_id
        self.logger = logger
        self._last = None
        self._logged_outside = 0
        self._log_wall = -math.inf

    def array(self, stamp: tuple[int, int], **state) -> DiagnosticArray:
        """The DiagnosticArray of one status (see :meth:`status`), stamped ``stamp``."""
        msg = DiagnosticArray()
        msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
        msg.status = [self.status(**state)]
        return msg

    def status(self, *, sim_time: float, walkers: int, paused: bool, rtf: float,
               stats: dict, removed_outside: int, refused: int,
               wall: float | None = None) -> DiagnosticStatus:
        """The status now. ``stats``: the node's counters (steps, step_s, step_max_s,
        frames, publish_s, spawned, lost_nonfinite); ``removed_outside``: walkers
        removed at the bounds in all; ``refused``: requests refused in all."""
        wall = time.monotonic() if wall is None else wall
        now = {"wall": wall, "sim": sim_time, "steps": stats["steps"],
               "step_s": stats["step_s"], "frames": stats["frames"],
               "publish_s": stats["publish_s"], "outside": removed_outside,
               "nonfinite": stats["lost_nonfinite"]}
        last = self._last or dict(now, wall=wall - PERIOD_S)
        self._last = now
        d = {k: now[k] - last[k] for k in now}
        step_max_ms = 1e3 * stats.get("step_max_s", 0.0)
        stats["step_max_s"] = 0.0          # the largest step since the last status
        achieved = d["sim"] / d["wall"] if d["wall"] > 0 and not paused else math.nan
        step_ms = 1e3 * d["step_s"] / d["steps"] if d["steps"] else math.nan
        pub_ms = 1e3 * d["publish_s"] / d["frames"] if d["frames"] else math.nan
        self._log_outside(removed_outside, wall)

        level, words = DiagnosticStatus.OK, ["paused" if paused else "running"]
        if not paused and rtf > 0 and d["steps"] and achieved < BEHIND * rtf:
            level = DiagnosticStatus.WARN
            words = [f"cannot keep up: achieved real-time factor {achieved:.2f} of {rtf:g}"]
        if d["outside"]:
            level = DiagnosticStatus.WARN
            words.append(f"{d['outside']} walkers removed at the world's bounds")
        if d["nonfinite"]:
            level = DiagnosticStatus.WARN
            words.append(f"{d['nonfinite']} walkers removed with a non-finite state")
        values = {
            "walkers": walkers, "sim_time_s": f"{sim_time:.3f}", "paused": paused,
            "real_time_factor_requested": f"{rtf:g}",
            "real_time_factor_achieved": _num(achieved, 3),
            "step_ms": _num(step_ms, 3), "step_ms_max": _num(step_max_ms, 3),
            "steps": d["steps"], "publish_ms": _num(pub_ms, 3), "frames": d["frames"],
            "removed_at_bounds": removed_outside,
            "removed_at_bounds_recent": d["outside"],
            "removed_nonfinite": now["nonfinite"], "spawned": stats["spawned"],
            "refused_requests": refused}
        return DiagnosticStatus(
            level=level, name=self.name, message="; ".join(words),
            hardware_id=self.hardware_id,
            values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()])

    def _log_outside(self, total: int, wall: float) -> None:
        new = total - self._logged_outside
        if new <= 0 or wall - self._log_wall < LOG_EVERY_S:
            return
        self.logger.warning(
            f"{new} walkers walked more than 5 m past the world's bounds and were removed "
            f"({total} in all); widen world.bounds or give them goals inside it")
        self._logged_outside = total
        self._log_wall = wall


def _num(x: float, digits: int) -> str:
    """A measurement, or "n/a" when there is none (no step, no frame, paused)."""
    return "n/a" if not math.isfinite(x) else f"{x:.{digits}f}"


def _text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)
