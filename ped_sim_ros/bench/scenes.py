"""The benchmark corridor: one builder for the core, trail and node sections, and the
parameter sets the bench runs it with (``PARAM_SETS``)."""
from __future__ import annotations

import numpy as np

from ped_sim_ros.core.params import SocialForceParams
from ped_sim_ros.core.sim import Simulation

CORRIDOR_WIDTH = 10.0

#: The social force parameter sets of the bench, by the name its rows carry:
#:  hm95     the published [HM95] values (ellipse step time 2 s), with the ellipse along
#:           the velocity and no fluctuations: the package defaults before issue 14, so
#:           the set of every earlier figure and of the comparison with the peers
#:           (``SocialForceParams.preset("hm95")`` spans the ellipse along the desired
#:           direction instead, Eq7 as written: same size, same cost);
#:  default  the package defaults (issue 14's set: step time 0.8 s, V0 2.5, c 0.3, R 0.1,
#:           fluctuations 0.1), what a user gets: smaller ellipses, so shorter lists.
#: Rows without a ``params`` field (bench JSON from before) are hm95 rows.
PARAM_SETS = ("hm95", "default")


def param_set(name: str) -> SocialForceParams:
    """The ``SocialForceParams`` of a bench set (``PARAM_SETS``)."""
    if name == "hm95":
        return SocialForceParams.preset("hm95", ellipse_axis="velocity")
    if name == "default":
        return SocialForceParams()
    raise ValueError(f"params: expected one of {', '.join(PARAM_SETS)}, got {name!r}")


def corridor(n: int, density: float, parallel: bool = True, seed: int = 0, params=None,
             width: float = CORRIDOR_WIDTH, length: float | None = None) -> Simulation:
    """Periodic bidirectional corridor (walls at y = 0 and y = width, x wraps) holding
    n walkers, half walking each way; its length is n / (density width) unless given.
    ``params``: a ``SocialForceParams``, a name of ``PARAM_SETS`` or None (the
    package defaults)."""
    if isinstance(params, str):
        params = param_set(params)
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
