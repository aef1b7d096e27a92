"""Contacts between walkers and robots: walkers never step into a robot's footprint.

A walker's body is a disc of ``body_radius`` (default 0.2 m), a robot's footprint a disc
of its radius R. They are in contact when their centres are closer than R + body_radius.

``guard_footprints`` is the robot counterpart of ``world.guard_crossings``: after the
integrator has moved the walkers, a step old -> new whose path comes closer to a robot
centre than R + body_radius is cancelled (the walker stays where it was and loses the
velocity component towards the robot, as a wall keeps only the along-wall component).
The test is on the whole step, not only its end point (nearest point of the step's
segment to the robot centre), so no step tunnels through a footprint. A walker that is
already inside a footprint (the robot drove into it: a contact) may move in any way that
does not bring it closer to the robot centre, so it can get out.

A robot that drives into a walker is a contact *event*, counted by
``socnav.SocNavMeter``; ``footprint_overlaps`` is the one definition both use.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

#: default radius of a walker's body disc, m (issue 13; shoulder half-width ~0.2 m)
BODY_RADIUS = 0.2


@njit(cache=True)
def guard_footprints(old, pos, vel, n, rob_pos, rob_radius, body_radius, period):
    """Cancel walker steps old[i] -> pos[i] that bring the body into a robot footprint.

    ``period`` > 0 is the length of a periodic x axis (minimum image, for the step and
    the robot's offset, so it may run after the wrap), 0 for none. Run it after the wall
    guard (a cancelled step returns to ``old``, which is on the right side of every
    wall). Returns the number of cancelled steps."""
    hits = 0
    nr = rob_pos.shape[0]
    if nr == 0:
        return 0
    for i in range(n):
        ox = old[i, 0]
        oy = old[i, 1]
        mx = pos[i, 0] - ox
        my = pos[i, 1] - oy
        if period > 0.0:            # the step as made, across a periodic wrap
            mx -= period * np.rint(mx / period)
        m2 = mx * mx + my * my
        for r in range(nr):
            # robot centre relative to the walker's old position (minimum image)
            cx = rob_pos[r, 0] - ox
            cy = rob_pos[r, 1] - oy
            if period > 0.0:
                cx -= period * np.rint(cx / period)
            lim = rob_radius[r] + body_radius
            d_old = math.sqrt(cx * cx + cy * cy)
            if d_old - math.sqrt(m2) >= lim:
                continue            # too far for this step to reach the footprint
            t = 0.0
            if m2 > 0.0:
                t = min(max((cx * mx + cy * my) / m2, 0.0), 1.0)
            ex = t * mx - cx
            ey = t * my - cy
            d_min = math.sqrt(ex * ex + ey * ey)
            if d_min < lim and d_min < d_old:
                pos[i, 0] = ox
                pos[i, 1] = oy
                if d_old > 0.0:
                    ux = cx / d_old             # unit vector walker -> robot
                    uy = cy / d_old
                    vn = vel[i, 0] * ux + vel[i, 1] * uy
                    if vn > 0.0:
                        vel[i, 0] -= vn * ux
                        vel[i, 1] -= vn * uy
                hits += 1
                break
    return hits


def footprint_overlaps(center, radius: float, positions, body_radius: float = BODY_RADIUS):
    """Rows of the walkers whose body overlaps the footprint disc (center, radius)."""
    pos = np.asarray(positions, np.float64).reshape(-1, 2)
    if len(pos) == 0:
        return np.zeros(0, np.int64)
    d2 = (pos[:, 0] - center[0]) ** 2 + (pos[:, 1] - center[1]) ** 2
    return np.nonzero(d2 < (radius + body_radius) ** 2)[0]
