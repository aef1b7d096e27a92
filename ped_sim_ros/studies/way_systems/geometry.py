"""Geometry of a way system: entry points, the direct and the minimal (Steiner) way
systems and their exact lengths, and lengths clipped by the entry disks as measured."""
from __future__ import annotations

import math

import numpy as np

SQRT3 = math.sqrt(3.0)
KINDS = ("triangle", "square")


def entry_points(kind: str, a: float, margin: float = 0.0) -> np.ndarray:
    """Corners of an equilateral triangle or a square of side ``a`` (m), lower-left
    corner at (margin, margin)."""
    if kind == "triangle":
        pts = [(0.0, 0.0), (a, 0.0), (0.5 * a, 0.5 * SQRT3 * a)]
    elif kind == "square":
        pts = [(0.0, 0.0), (a, 0.0), (a, a), (0.0, a)]
    else:
        raise ValueError(f"kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    return np.array(pts) + margin


def direct_segments(entries) -> np.ndarray:
    """The direct way system: a straight line between every pair of entries (k, 4)."""
    e = np.asarray(entries, float)
    return np.array([(*e[i], *e[j]) for i in range(len(e)) for j in range(i + 1, len(e))])


def steiner_segments(entries) -> np.ndarray:
    """The minimal way system (Steiner tree) of an equilateral triangle (a star from the
    centre) or a square (two Steiner points on the mid-line, 120 degrees everywhere)."""
    e = np.asarray(entries, float)
    if len(e) == 3:
        c = e.mean(0)
        return np.array([(*c, *p) for p in e])
    if len(e) == 4:
        c = e.mean(0)
        a = np.linalg.norm(e[1] - e[0])
        d = 0.5 * a / SQRT3                        # Steiner points at c -+ (a/2 - d) x
        ex = (e[1] - e[0]) / a
        s1 = c - (0.5 * a - d) * ex
        s2 = c + (0.5 * a - d) * ex
        return np.array([(*s1, *e[0]), (*s1, *e[3]), (*s2, *e[1]), (*s2, *e[2]),
                         (*s1, *s2)])
    raise ValueError(f"entries: expected 3 or 4 points, got {len(e)}")


def reference_length(kind: str, a: float, which: str) -> float:
    """Exact lengths: direct 3a | (4 + 2 sqrt 2) a; minimal sqrt(3) a | (1 + sqrt 3) a."""
    table = {("triangle", "direct"): 3.0, ("triangle", "minimal"): SQRT3,
             ("square", "direct"): 4.0 + 2.0 * math.sqrt(2.0),
             ("square", "minimal"): 1.0 + SQRT3}
    if (kind, which) not in table:
        raise ValueError(f"expected kind in {KINDS} and which in (direct, minimal), got "
                         f"{kind!r}, {which!r}")
    return table[(kind, which)] * a


def clipped_length(segments, centres, radius: float, step: float = 0.005) -> float:
    """Length of the union of segments outside the disks of ``radius`` around
    ``centres`` (each segment sampled every ``step`` m; overlaps are not merged)."""
    segs = np.asarray(segments, float).reshape(-1, 4)
    c = np.asarray(centres, float).reshape(-1, 2)
    total = 0.0
    for x0, y0, x1, y1 in segs:
        L = math.hypot(x1 - x0, y1 - y0)
        k = max(int(math.ceil(L / step)), 1)
        t = (np.arange(k) + 0.5) / k
        pts = np.column_stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)])
        if len(c):
            d = np.min(np.hypot(pts[:, None, 0] - c[None, :, 0],
                                pts[:, None, 1] - c[None, :, 1]), axis=1)
            total += L * float(np.mean(d > radius))
        else:
            total += L
    return total
