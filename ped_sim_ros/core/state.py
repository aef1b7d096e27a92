"""Crowd state as a structure of arrays, owned by one object.

Rows 0..n-1 are the live walkers; arrays grow by doubling, so adding is amortised O(1).
Removing swaps in the last rows (O(k) for k removals) and ids never change meaning:
the id is what subscribers see, the row is an implementation detail. ``permute``
reorders the rows (``Simulation`` keeps them sorted by cell, so that the kernels read
neighbours one after the other); every field moves with its row, the id included, so
``rows_of`` finds each walker where it went.
"""
from __future__ import annotations

import numpy as np
from numba import prange

from .threads import chunk, pick, twins

_FIELDS = {
    # name: (dtype, trailing shape)
    "pos": (np.float64, (2,)),       # m
    "vel": (np.float64, (2,)),       # m/s
    "v0": (np.float64, ()),          # desired speed, m/s
    "tau": (np.float64, ()),         # relaxation time, s
    "flow": (np.int64, ()),          # flow / group index (colour, statistics)
    "route": (np.int64, ()),         # index into Simulation.routes
    "stage": (np.int64, ()),         # position within the route
    "dest": (np.int64, ()),          # current destination index (cache of route[stage])
    "id": (np.int64, ()),            # stable walker id
    "born": (np.float64, ()),        # sim time of entry, s
}


class CrowdState:
    def __init__(self, capacity: int = 64):
        self.n = 0
        self.next_id = 0
        self._cap = 0
        self._spare: dict[str, np.ndarray] = {}   # permute's gather targets
        for name, (dt, shape) in _FIELDS.items():
            setattr(self, "_" + name, np.zeros((0,) + shape, dt))
        self._grow(max(capacity, 1))

    # live views ------------------------------------------------------------------
    def __getattr__(self, name):
        if name in _FIELDS:
            return object.__getattribute__(self, "_" + name)[: self.n]
        raise AttributeError(name)

    def raw(self, name: str) -> np.ndarray:
        """The whole backing array (rows >= n are garbage); for numba kernels."""
        return getattr(self, "_" + name)

    def __len__(self) -> int:
        return self.n

    def _grow(self, cap: int) -> None:
        for name, (dt, shape) in _FIELDS.items():
            old = getattr(self, "_" + name)
            new = np.zeros((cap,) + shape, dt)
            new[: self.n] = old[: self.n]
            setattr(self, "_" + name, new)
        self._cap = cap

    # mutation --------------------------------------------------------------------
    def add(self, pos, vel, v0, tau, flow, route, stage, dest, born) -> np.ndarray:
        pos = np.asarray(pos, np.float64).reshape(-1, 2)
        k = len(pos)
        if self.n + k > self._cap:
            self._grow(max(2 * self._cap, self.n + k))
        sl = slice(self.n, self.n + k)
        self._pos[sl] = pos
        self._vel[sl] = np.asarray(vel, np.float64).reshape(-1, 2) if vel is not None else 0.0
        self._v0[sl] = v0
        self._tau[sl] = tau
        self._flow[sl] = flow
        self._route[sl] = route
        self._stage[sl] = stage
        self._dest[sl] = dest
        self._born[sl] = born
        ids = np.arange(self.next_id, self.next_id + k, dtype=np.int64)
        self._id[sl] = ids
        self.next_id += k
        self.n += k
        return ids

    def remove_rows(self, rows) -> np.ndarray:
        """Remove the given rows; returns the ids removed."""
        rows = np.unique(np.asarray(rows, np.int64))
        if len(rows) == 0:
            return np.zeros(0, np.int64)
        if rows[0] < 0 or rows[-1] >= self.n:
            raise IndexError("row out of range")
        removed = self._id[rows].copy()
        keep = np.ones(self.n, bool)
        keep[rows] = False
        new_n = self.n - len(rows)
        # rows past new_n that survive move into the holes below new_n
        holes = rows[rows < new_n]
        movers = np.nonzero(keep[new_n:])[0] + new_n
        for name in _FIELDS:
            a = getattr(self, "_" + name)
            a[holes] = a[movers]
        self.n = new_n
        return removed

    def permute(self, order, threads: int = 1) -> None:
        """Reorder the live rows: row r becomes the old row order[r] (order: a
        permutation of 0..n-1). All fields move together, so each id keeps its data.
        Each field is gathered into a spare array of the same capacity (on ``threads``
        chunks of rows), which then becomes the field: no copy back."""
        order = np.ascontiguousarray(order, np.int64)
        if order.shape != (self.n,):
            raise ValueError(f"order: expected a permutation of {self.n} rows, got shape "
                             f"{order.shape}")
        spare = self._spare
        for name in _FIELDS:
            a = getattr(self, "_" + name)
            b = spare.get(name)
            if b is None or b.shape != a.shape:
                b = np.empty_like(a)
            kern, nchunk = pick(_TAKE1 if a.ndim == 1 else _TAKE2, self.n, threads,
                                light=True)
            kern(a, order, b, self.n, nchunk)
            setattr(self, "_" + name, b)
            spare[name] = a
        self._spare = spare

    def rows_of(self, ids) -> np.ndarray:
        """Rows of the given ids (-1 where an id is not live)."""
        ids = np.asarray(ids, np.int64).reshape(-1)
        live = self._id[: self.n]
        order = np.argsort(live, kind="stable")
        pos = np.searchsorted(live[order], ids)
        pos = np.clip(pos, 0, max(self.n - 1, 0))
        out = np.full(len(ids), -1, np.int64)
        if self.n:
            hit = live[order][pos] == ids
            out[hit] = order[pos][hit]
        return out

    def clear(self) -> None:
        self.n = 0


def _take1(src, order, dst, n, nchunk):
    """dst[r] = src[order[r]] for r < n (1-d fields), in ``nchunk`` chunks of rows."""
    for t in prange(nchunk):
        lo, hi = chunk(t, nchunk, n)
        for r in range(lo, hi):
            dst[r] = src[order[r]]


def _take2(src, order, dst, n, nchunk):
    """dst[r, :] = src[order[r], :] for r < n (2-d fields)."""
    for t in prange(nchunk):
        lo, hi = chunk(t, nchunk, n)
        for r in range(lo, hi):
            k = order[r]
            for c in range(src.shape[1]):
                dst[r, c] = src[k, c]


_TAKE1 = twins(_take1)
_TAKE2 = twins(_take2)
