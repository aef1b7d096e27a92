"""The integrator: one step of the equation of motion for every walker.

Semi-implicit (symplectic) Euler of [HMS94] Eq1 (dv/dt = f + fluctuations) and Eq9
(dr/dt = v), with the speed cap of [HM95]. The forces come from ``forces``; after the
step ``borders.guard_crossings`` cancels any move through a wall. ``ADVANCE`` (the
parallel and serial compilations of ``_advance``) runs integrator, guard and periodic
wrap together over chunks of rows (``threads``).
"""
from __future__ import annotations

import math

from numba import njit, prange

from .borders import guard_crossings
from .neighbours import wrap_x
from .threads import chunk, twins


@njit(cache=True)
def integrate(pos, vel, acc, v0, n, dt, vmax_factor, noise_kick):
    """Semi-implicit (symplectic) Euler, [HMS94] Eq1 + Eq9 with the speed cap of [HM95]:

        w = v + dt f + fluctuation,  v = w * min(1, v_max / |w|),  r += dt v   (new v)

    ``noise_kick`` (n,2) holds the fluctuation increments (noise * sqrt(dt) * N(0,1)), or
    is empty when the fluctuation strength is zero.
    """
    has_noise = noise_kick.shape[0] >= n and n > 0
    for i in range(n):
        wx = vel[i, 0] + dt * acc[i, 0]
        wy = vel[i, 1] + dt * acc[i, 1]
        if has_noise:
            wx += noise_kick[i, 0]
            wy += noise_kick[i, 1]
        sp = math.sqrt(wx * wx + wy * wy)
        vm = vmax_factor * v0[i]
        if sp > vm:
            wx *= vm / sp
            wy *= vm / sp
        vel[i, 0] = wx
        vel[i, 1] = wy
        pos[i, 0] += dt * wx
        pos[i, 1] += dt * wy


def _advance(pos, vel, acc, v0, n, dt, vmax_factor, noise_kick, old, borders, periodic,
             x0, period, nchunk, hits):
    """One step of every walker, in ``nchunk`` chunks of rows: keep the old position,
    ``integrate``, cancel the moves through a wall (``borders.guard_crossings``), wrap x
    in a periodic world. Each row's result is that of the three in sequence over all
    rows (each is row by row), however the rows are split; hits[t] counts the
    cancelled moves of chunk t."""
    has_noise = noise_kick.shape[0] >= n
    for t in prange(nchunk):
        lo, hi = chunk(t, nchunk, n)
        for i in range(lo, hi):
            old[i, 0] = pos[i, 0]
            old[i, 1] = pos[i, 1]
        kick = noise_kick[lo:hi] if has_noise else noise_kick[:0]
        integrate(pos[lo:hi], vel[lo:hi], acc[lo:hi], v0[lo:hi], hi - lo, dt, vmax_factor,
                  kick)
        hits[t] = guard_crossings(old[lo:hi], pos[lo:hi], vel[lo:hi], hi - lo, borders)
        if periodic:
            for i in range(lo, hi):
                pos[i, 0] = wrap_x(pos[i, 0], x0, period)


#: ``_advance`` on all cores and on one (the same results bit for bit, threads.py).
ADVANCE = twins(_advance)
