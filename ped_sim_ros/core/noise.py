"""The fluctuations of Eq1: each step's Gaussian kicks, drawn on all cores.

[HMS94] Eq1 adds a fluctuation term to the acceleration; the integrator
(``integrate``) adds it to the velocity as a Wiener increment, noise sqrt(dt) xi with
xi ~ N(0, 1) per walker and axis, ``SocialForceParams.noise`` in m/s^1.5.

Drawing 2 n normals was the last serial part of a step (numpy's ziggurat, about 11 ns
a number, 8 % of a one-thread step at the default set; docs/performance.md). Here the
rows are cut into *pieces*, each drawn from a stream of its own, and the pieces run on
numba's threads:

* the number of pieces depends on n only, never on the threads: P = 1 below
  ``SPLIT_MIN`` rows, else min(n // PIECE_ROWS, MAX_PIECES); piece k holds the rows
  [k n / P, (k + 1) n / P). So one thread and two give the same kicks bit for bit.
* piece 0 is the simulation's own generator (``Simulation.rng``), pieces 1.. are
  generators spawned from it once (``Generator.spawn``: independent streams that do not
  advance the parent's). With one piece the kicks are exactly what
  ``rng.normal(0, std, (n, 2))`` gave before (numba's Generator runs numpy's ziggurat
  on numpy's bit generator, same numbers in the same order), so crowds below
  ``SPLIT_MIN`` -- every scenario and phenomenon run of the repository -- keep their
  results.
* each piece is at least ``PIECE_ROWS`` rows: handing a Generator to a compiled
  function costs about 6 us (measured, numba 0.68, calling the compiled entry point,
  which skips the dispatcher's 25 us of type resolution), which 4096 rows (90 us of
  draws) amortise.

Measured on the 2-core machine (2 n normals, microseconds, numpy serial vs pieces on
two threads): 10,000 walkers 246 -> 123, 100,000 walkers 2410 -> 1030.
"""
from __future__ import annotations

import numpy as np
from numba import prange, typeof

from .threads import twins

#: From this many rows the kicks are drawn in more than one piece.
SPLIT_MIN = 8192
#: Rows per piece at least (the cost of handing one Generator to the kernel).
PIECE_ROWS = 4096
#: Pieces at most (generators spawned): room for four cores.
MAX_PIECES = 4


def pieces(n: int) -> int:
    """How many pieces (streams) the kicks of n rows are drawn in (module docstring)."""
    if n < SPLIT_MIN:
        return 1
    return int(min(n // PIECE_ROWS, MAX_PIECES))


def _fill(gens, out, n, std, P):
    """out[:n] = std * N(0, 1), row-major; piece k of P from gens[k] (rows k n/P ..)."""
    for k in prange(P):
        g = gens[k]
        lo = (k * n) // P
        hi = ((k + 1) * n) // P
        for i in range(lo, hi):
            out[i, 0] = std * g.standard_normal()
            out[i, 1] = std * g.standard_normal()


#: ``_fill`` on all cores and on one, compiled per number of pieces (a tuple of P
#: generators: each one handed over costs its 6 us) and kept in numba's on-disk cache
_FILL = twins(_fill)
#: (twin, pieces) -> the compiled entry point: calling it skips the dispatcher's type resolution
#: of the Generators (measured: 42 -> 17 us a call on two threads)
_ENTRY: dict = {}


def _run(twin: int, gens, out, n: int, std: float, P: int) -> None:
    key = (twin, len(gens))
    fn = _ENTRY.get(key)
    if fn is None:
        disp = _FILL[twin]
        disp(gens, out, n, std, P)                 # compiles or loads (once per process)
        args = tuple(typeof(a) for a in (gens, out, n, std, P))
        _ENTRY[key] = disp.overloads[args].entry_point
        return
    fn(gens, out, n, std, P)


class Fluctuations:
    """The kicks noise sqrt(dt) xi of every step, for the rows of a crowd (module
    docstring). ``rng`` is the simulation's generator (piece 0)."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self._gens: tuple = ()
        self._out = np.empty((0, 2))

    def draw(self, n: int, std: float, threads: int) -> np.ndarray:
        """(n, 2) kicks std * N(0, 1); the array is reused by the next draw."""
        P = pieces(n)
        if P == 1:
            return self.rng.normal(0.0, std, (n, 2))
        if not self._gens:
            self._gens = (self.rng, *self.rng.spawn(MAX_PIECES - 1))
        if len(self._out) < n:
            self._out = np.empty((max(n, 2 * len(self._out)), 2))
        out = self._out[:n]
        _run(0 if threads > 1 else 1, self._gens[:P], out, int(n), float(std), P)
        return out
