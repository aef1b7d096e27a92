"""When walkers enter: the arrival schedule of a scenario's flows.

Each flow (``scenario.Flow``: ``initial``, ``rate``, ``process``, ``start``, ``stop``)
brings an initial crowd at t = 0 and then arrivals at ``rate`` per second between
``start`` and ``stop``, as a Poisson process (exponential gaps) or regularly (one every
1/rate s). ``FlowScheduler`` draws the schedule from its own seeded generator, so the
headless ``scenario_run.ScenarioRun`` and the ROS scenario node inject the same walkers at the
same times for the same seed.
"""
from __future__ import annotations

import math

import numpy as np


class FlowScheduler:
    """When each flow of a scenario injects walkers: an initial crowd, then arrivals at
    ``rate`` per second between ``start`` and ``stop``, Poisson (exponential gaps) or
    regular. Seeded, shared by the headless runner and the ROS scenario node, so both
    produce the same schedule for the same seed."""

    def __init__(self, flows, seed: int):
        self.flows = list(flows)
        self.rng = np.random.default_rng([int(seed), 7919])
        self.next_t = []
        for f in self.flows:
            self.next_t.append(self._first(f))

    def _gap(self, f) -> float:
        if f.rate <= 0:
            return math.inf
        if f.process == "regular":
            return 1.0 / f.rate
        return float(self.rng.exponential(1.0 / f.rate))

    def _first(self, f) -> float:
        if f.rate <= 0:
            return math.inf
        return float(f.start) + (self._gap(f) if f.process == "poisson" else 0.0)

    def initial(self):
        """[(flow index, count)] of the initial crowd."""
        return [(i, int(f.initial)) for i, f in enumerate(self.flows) if f.initial > 0]

    def due(self, t: float):
        """[(flow index, count)] of arrivals with times <= t since the last call."""
        out = []
        for i, f in enumerate(self.flows):
            k = 0
            while self.next_t[i] <= t and (f.stop is None or self.next_t[i] <= f.stop):
                k += 1
                self.next_t[i] += self._gap(f)
            if k:
                out.append((i, k))
        return out
