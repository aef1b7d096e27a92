"""How deep a trail gets: the depth one passage digs (Eq7 on the walker's path) and the
steady depth of one pair's trail, which sets the threshold of the network."""
from __future__ import annotations

import math

import numpy as np

from ped_sim_ros.studies.way_systems.scenarios import way_geometry


def pass_depth(step_time: float, speed: float, sigma: float, cutoff: float) -> float:
    """Time-integral (s) of V_a/V0 on the centre line of one walker's path, i.e. how deep
    (in units of q V0) one passage makes a trail: (1/v) int e^{-b/sigma} dxi along the
    path, b = 0 on the focal segment (length s = v step_time) and b = sqrt(e (s + e))
    at a distance e beyond either end (Eq7 on the axis), cut at b = cutoff."""
    s = speed * step_time
    e_c = 0.5 * (-s + math.sqrt(s * s + 4.0 * cutoff * cutoff))
    e = np.linspace(0.0, e_c, 20001)
    tail = np.trapezoid(np.exp(-np.sqrt(e * (s + e)) / sigma), e)
    return (s + 2.0 * tail) / speed


#: The network is the set of cells deeper than this fraction of D_pair [P]
#: (docs/trails.md: validated on synthetic fields; 1/4 keeps a direct trail of one pair
#: whose walkers spread over a metre).
THRESHOLD_FRACTION = 0.25


def pair_depth(scenario) -> float:
    """D_pair (m^2/s^2): steady depth of the trail of one pair of entries if all its
    walkers (both directions, ``rate`` each) used one line: 2 nu T q V0 c_pass, with
    c_pass = ``pass_depth`` at the mean desired speed."""
    geo = way_geometry(scenario)
    if geo is None:
        raise ValueError("scenario: expected a way-system scenario (metrics.way_system)")
    tp, sf = scenario.trail, scenario.social_force
    c = pass_depth(sf.step_time, sf.speed_mean, tp.sigma, tp.cutoff)
    return 2.0 * geo["rate"] * tp.T * tp.q * tp.V0 * c


