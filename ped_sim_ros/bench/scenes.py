"""The benchmark corridor: one builder for the core, trail and node sections."""
from __future__ import annotations

import numpy as np

from ped_sim_ros.core.params import SocialForceParams
from ped_sim_ros.core.sim import Simulation

CORRIDOR_WIDTH = 10.0


def corridor(n: int, density: float, parallel: bool = True, seed: int = 0, params=None,
             width: float = CORRIDOR_WIDTH, length: float | None = None) -> Simulation:
    """Periodic bidirectional corridor (walls at y = 0 and y = width, x wraps) holding
    n walkers, half walking each way; its length is n / (density width) unless given."""
    W = float(width)
    L = float(length) if length is not None else n / (density * W)
    sim = Simulation((0, 0, L, W), walls=[[[0, 0], [L, 0]], [[0, W], [L, W]]],
                     periodic_x=True, params=params or SocialForceParams(), seed=seed,
                     parallel=parallel)
    de, dw = sim.add_destination(direction=(1, 0)), sim.add_destination(direction=(-1, 0))
    re, rw = sim.add_route([de]), sim.add_route([dw])
    rng = np.random.default_rng(seed)
    xy = np.column_stack([rng.uniform(0, L, n), rng.uniform(0.3, W - 0.3, n)])
    half = n // 2
    v = sim.sample_speeds(n)
    sim.add_walkers(xy[:half], re, 0, v0=v[:half],
                    vel=np.column_stack([v[:half], np.zeros(half)]))
    sim.add_walkers(xy[half:], rw, 1, v0=v[half:],
                    vel=np.column_stack([-v[half:], np.zeros(n - half)]))
    return sim
