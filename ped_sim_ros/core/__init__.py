"""Physics core: numpy + numba, no ROS import.

The social force model: parameters and presets ``params``, the walkers ``state``, the
force law ``forces`` (Eq3-Eq8), neighbour search ``neighbours``, the integrator
``integrate``, walls ``borders``, ways round them ``routes``, where walkers go
``destinations``, the loop ``sim`` (timed by ``step_clock``), a scenario's run
``scenario_run`` and the arrival schedule ``flows``. Trails: ``trail`` (the trail
potential V_tr) and ``lattice`` (the simplified model of non-directed trails, Fig. 5).
Shared pieces: ``space`` (cell index, minimum image, bilinear lookup, segment tests),
``geometry`` (areas, polygons), ``maps`` (occupancy grids), ``spec``
(errors and parsing of specifications). Measurements: ``metrics``.
"""
from .params import SocialForceParams, TrailParams
from .sim import Simulation
from .state import CrowdState

__all__ = ["SocialForceParams", "TrailParams", "Simulation", "CrowdState"]
