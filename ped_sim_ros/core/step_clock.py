"""Where the time of a step goes: ``StepClock`` times the phases of
``Simulation.step`` for the benchmark's shares (``ped-sim bench``); ``NO_CLOCK`` is the
clock of an untimed step."""
from __future__ import annotations

import time


class StepClock:
    """Wall time of the phases of ``Simulation.step`` (``sim.timings = StepClock()``):
    seconds[phase] accumulates over the steps taken; ``steps`` counts them, ``total``
    their whole time. With ``split_borders`` the pair kernel runs a second time, without
    borders, into a scratch array, so that the bench can split the forces between pairs
    and borders; that run is left out of ``total``. Phases: sort, desired, lists,
    forces, forces_without_borders (not counted), extra_forces, integration, arrivals,
    post_step."""

    def __init__(self, split_borders: bool = False):
        self.split_borders = bool(split_borders)
        self.seconds: dict[str, float] = {}
        self.steps = 0
        self.total = 0.0
        self._t = self._t0 = 0.0
        self._skipped = 0.0

    def start(self) -> None:
        self._t = self._t0 = time.perf_counter()
        self._skipped = 0.0

    def mark(self, phase: str, counted: bool = True) -> None:
        t = time.perf_counter()
        self.seconds[phase] = self.seconds.get(phase, 0.0) + (t - self._t)
        if not counted:
            self._skipped += t - self._t
        self._t = t

    def stop(self) -> None:
        self.total += time.perf_counter() - self._t0 - self._skipped
        self.steps += 1


class _NoClock:
    """The clock of an untimed step: does nothing."""

    split_borders = False

    def start(self) -> None:
        pass

    def mark(self, phase: str, counted: bool = True) -> None:
        pass

    def stop(self) -> None:
        pass


NO_CLOCK = _NoClock()
