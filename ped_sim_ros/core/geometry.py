"""Geometry of a world: the areas walkers start in and head for, and polygons. Numpy.

``Area``
    Where walkers start and where they go: ``rect`` [x0, y0, x1, y1], ``circle``
    [x, y, r], ``point`` [x, y] (radius 0; arrival tolerance is the caller's
    ``goal_radius``) or ``polygon`` [[x, y], ...] (simple, any orientation). Each can
    test containment, sample uniformly inside, and project points onto itself.

Polygons and wall lines
    Borders are straight segments stored as rows ``x0, y0, x1, y1`` (an (M, 4) array):
    ``polyline_segments`` (open wall lines), ``polygon_segments`` (closed obstacle
    outlines), ``point_in_polygon``, ``polygon_area``, ``polygon_self_crossing``. The
    segment tests themselves (crossing, nearest point) are in ``space``.

Errors in specifications raise ``spec.SpecError`` (``field: expected ..., got ...``);
the scenario loader prefixes it with the file and the field path.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .space import as_points, nearest_on_segments, segments_intersect
from .spec import SpecError, kind_of, parse_numbers, parse_points, show

AREA_KINDS = ("rect", "circle", "point", "polygon")


# --------------------------------------------------------------------------- polygons
def polyline_segments(points) -> np.ndarray:
    """Segments (k-1, 4) of an open polyline through k points, rows x0, y0, x1, y1."""
    p = as_points(points)
    if len(p) < 2:
        return np.zeros((0, 4))
    return np.hstack([p[:-1], p[1:]])


def polygon_segments(points) -> np.ndarray:
    """Segments (k, 4) of the closed outline of a polygon (the last vertex joins the
    first; a repeated closing vertex is not doubled)."""
    p = as_points(points)
    if len(p) >= 2 and np.array_equal(p[0], p[-1]):
        p = p[:-1]
    if len(p) < 2:
        return np.zeros((0, 4))
    return np.hstack([p, np.roll(p, -1, axis=0)])


def point_in_polygon(points, polygon) -> np.ndarray:
    """Even-odd (crossing number) test, bool (N,). Points exactly on an edge may fall
    either way; ``Area.contains`` adds the boundary explicitly."""
    p = as_points(points)
    v = as_points(polygon)
    if len(v) >= 2 and np.array_equal(v[0], v[-1]):
        v = v[:-1]
    if len(v) < 3:
        return np.zeros(len(p), dtype=bool)
    x1, y1 = v[:, 0][None, :], v[:, 1][None, :]
    w = np.roll(v, -1, axis=0)
    x2, y2 = w[:, 0][None, :], w[:, 1][None, :]
    px, py = p[:, 0:1], p[:, 1:2]
    spans = (y1 > py) != (y2 > py)
    with np.errstate(invalid="ignore", divide="ignore"):
        xcross = x1 + (py - y1) * (x2 - x1) / np.where(spans, y2 - y1, 1.0)
    hits = spans & (px < xcross)
    return (np.count_nonzero(hits, axis=1) % 2) == 1


def polygon_area(polygon) -> float:
    """Signed area (shoelace): > 0 for counter-clockwise vertices."""
    v = as_points(polygon)
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def polygon_self_crossing(polygon) -> tuple[int, int] | None:
    """First pair of non-adjacent edges that touch (i, j), or None for a simple polygon."""
    segs = polygon_segments(polygon)
    k = len(segs)
    for i in range(k):
        hi = k - 1 if i == 0 else k  # edge 0 and edge k-1 are adjacent (closing vertex)
        if hi <= i + 2:
            continue
        # one vectorised test of edge i against all later non-adjacent edges (k calls, not
        # k^2 / 2: a 256-gon takes milliseconds), then the first edge it touches
        if segments_intersect(segs[i, :2], segs[i, 2:], segs[i + 2:hi])[0]:
            for j in range(i + 2, hi):
                if segments_intersect(segs[i, :2], segs[i, 2:], segs[j:j + 1])[0]:
                    return i, j
    return None


# --------------------------------------------------------------------------- areas
@dataclass(frozen=True)
class Area:
    """A source or goal region (see module docstring). Immutable and hashable.

    ``coords``: rect (x0, y0, x1, y1) with x0 < x1, y0 < y1; circle (x, y, r), r > 0;
    point (x, y); polygon ((x, y), ...) with >= 3 vertices, simple, non-zero area.
    """

    kind: str
    coords: tuple

    def __post_init__(self) -> None:
        kind = self.kind
        if kind not in AREA_KINDS:
            raise SpecError("", f"expected one of the area kinds {', '.join(AREA_KINDS)}",
                            show(kind))
        c = self.coords
        if kind == "rect":
            v = parse_numbers(c, 4, kind, "[x0, y0, x1, y1]")
            if not (v[0] < v[2] and v[1] < v[3]):
                raise SpecError(kind, "expected [x0, y0, x1, y1] with x0 < x1 and y0 < y1",
                                show(v))
            norm = tuple(v)
        elif kind == "circle":
            v = parse_numbers(c, 3, kind, "[x, y, r]")
            if not v[2] > 0:
                raise SpecError(kind, "expected [x, y, r] with radius r > 0", show(v))
            norm = tuple(v)
        elif kind == "point":
            norm = tuple(parse_numbers(c, 2, kind, "[x, y]"))
        else:
            pts = parse_points(c, kind, 3, "a list of at least 3 vertices [[x, y], ...]")
            if len(pts) > 3 and np.array_equal(pts[0], pts[-1]):
                pts = pts[:-1]
            bad = polygon_self_crossing(pts)
            if bad is not None:
                raise SpecError(kind, "expected a simple polygon (edges must not cross)",
                                f"edges {bad[0]} and {bad[1]} crossing")
            if abs(polygon_area(pts)) <= 1e-12:
                raise SpecError(kind, "expected vertices enclosing a non-zero area",
                                show(pts))
            norm = tuple((float(x), float(y)) for x, y in pts)
        object.__setattr__(self, "coords", norm)

    # construction ------------------------------------------------------------------
    @classmethod
    def rect(cls, x0, y0, x1, y1) -> "Area":
        return cls("rect", (x0, y0, x1, y1))

    @classmethod
    def circle(cls, x, y, r) -> "Area":
        return cls("circle", (x, y, r))

    @classmethod
    def point(cls, x, y) -> "Area":
        return cls("point", (x, y))

    @classmethod
    def polygon(cls, vertices) -> "Area":
        return cls("polygon", tuple(map(tuple, np.asarray(vertices, dtype=float).tolist())))

    @classmethod
    def from_spec(cls, obj) -> "Area":
        """Parse ``{'rect': [...]}``, ``{'circle': [...]}``, ``{'point': [...]}`` or
        ``{'polygon': [[x, y], ...]}`` (or return an Area unchanged). SpecError names
        the kind as field (e.g. ``rect: expected ...``)."""
        if isinstance(obj, Area):
            return obj
        expected = ("expected an area: one of {rect: [x0, y0, x1, y1]}, {circle: [x, y, r]},"
                    " {point: [x, y]}, {polygon: [[x, y], ...]}")
        if not isinstance(obj, dict) or len(obj) != 1:
            raise SpecError("", expected, f"{kind_of(obj)} {show(obj)}")
        (kind, coords), = obj.items()
        if kind not in AREA_KINDS:
            raise SpecError("", expected, f"unknown kind {show(kind)}")
        return cls(kind, coords)

    def to_dict(self) -> dict:
        if self.kind == "polygon":
            return {"polygon": [list(p) for p in self.coords]}
        return {self.kind: list(self.coords)}

    # properties --------------------------------------------------------------------
    @property
    def data(self) -> tuple:
        """Alias of ``coords`` (the numbers of the spec, as in ``to_dict``)."""
        return self.coords

    @property
    def vertices(self) -> np.ndarray:
        """Outline vertices (k, 2): the polygon, the rect's corners (counter-clockwise),
        a 32-gon for a circle, the point itself."""
        c = self.coords
        if self.kind == "polygon":
            return np.asarray(c, dtype=np.float64)
        if self.kind == "rect":
            return np.array([[c[0], c[1]], [c[2], c[1]], [c[2], c[3]], [c[0], c[3]]], float)
        if self.kind == "circle":
            a = np.linspace(0.0, 2 * np.pi, 32, endpoint=False)
            return np.stack([c[0] + c[2] * np.cos(a), c[1] + c[2] * np.sin(a)], axis=1)
        return np.array([c], dtype=np.float64)

    @property
    def center(self) -> np.ndarray:
        """Centre (2,): of the rect or circle, the point, the polygon's area centroid."""
        c = self.coords
        if self.kind == "rect":
            return np.array([(c[0] + c[2]) / 2, (c[1] + c[3]) / 2])
        if self.kind in ("circle", "point"):
            return np.array(c[:2], dtype=np.float64)
        v = self.vertices
        w = np.roll(v, -1, axis=0)
        cr = v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]
        a = cr.sum() / 2
        return np.array([((v[:, 0] + w[:, 0]) * cr).sum(), ((v[:, 1] + w[:, 1]) * cr).sum()]
                        ) / (6 * a)

    @property
    def bbox(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax)."""
        c = self.coords
        if self.kind == "rect":
            return tuple(c)
        if self.kind == "circle":
            return (c[0] - c[2], c[1] - c[2], c[0] + c[2], c[1] + c[2])
        if self.kind == "point":
            return (c[0], c[1], c[0], c[1])
        v = self.vertices
        return (float(v[:, 0].min()), float(v[:, 1].min()),
                float(v[:, 0].max()), float(v[:, 1].max()))

    @property
    def area(self) -> float:
        c = self.coords
        if self.kind == "rect":
            return (c[2] - c[0]) * (c[3] - c[1])
        if self.kind == "circle":
            return math.pi * c[2] ** 2
        if self.kind == "point":
            return 0.0
        return abs(polygon_area(self.vertices))

    def segments(self) -> np.ndarray:
        """Outline as segments (k, 4) (empty for a point)."""
        if self.kind == "point":
            return np.zeros((0, 4))
        return polygon_segments(self.vertices)

    # queries -----------------------------------------------------------------------
    def contains(self, points) -> np.ndarray:
        """bool (N,): inside or on the boundary. A point area contains only itself."""
        p = as_points(points)
        c = self.coords
        if self.kind == "rect":
            return ((p[:, 0] >= c[0]) & (p[:, 0] <= c[2])
                    & (p[:, 1] >= c[1]) & (p[:, 1] <= c[3]))
        if self.kind == "circle":
            return (p[:, 0] - c[0]) ** 2 + (p[:, 1] - c[1]) ** 2 <= c[2] ** 2
        if self.kind == "point":
            return (p[:, 0] == c[0]) & (p[:, 1] == c[1])
        inside = point_in_polygon(p, self.vertices)
        if not inside.all():
            _, d, _ = nearest_on_segments(p[~inside], self.segments())
            scale = max(1.0, max(abs(x) for xy in c for x in xy))
            inside[~inside] = d <= 1e-12 * scale
        return inside

    def nearest_point(self, points) -> np.ndarray:
        """(N, 2): the nearest point of the area; points inside return themselves."""
        p = as_points(points)
        c = self.coords
        if self.kind == "rect":
            return np.stack([np.clip(p[:, 0], c[0], c[2]), np.clip(p[:, 1], c[1], c[3])], 1)
        if self.kind == "point":
            return np.broadcast_to(np.array(c, dtype=np.float64), p.shape).copy()
        if self.kind == "circle":
            ctr = np.array(c[:2])
            d = p - ctr
            r = np.hypot(d[:, 0], d[:, 1])
            out = p.copy()
            outside = r > c[2]
            out[outside] = ctr + d[outside] * (c[2] / r[outside])[:, None]
            return out
        out = p.copy()
        outside = ~self.contains(p)
        if outside.any():
            q, _, _ = nearest_on_segments(p[outside], self.segments())
            out[outside] = q
        return out

    def distance(self, points) -> np.ndarray:
        """(N,) distance to the area, 0 inside."""
        p = as_points(points)
        q = self.nearest_point(p)
        return np.hypot(p[:, 0] - q[:, 0], p[:, 1] - q[:, 1])

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` points (n, 2) uniformly distributed inside the area.

        rect: independent uniform coordinates; circle: radius r sqrt(u) (uniform in
        area); polygon: rejection from the bounding box (exactly uniform; the batch size
        follows the acceptance ratio area/bbox so thin polygons stay cheap).
        """
        n = int(n)
        if n < 0:
            raise ValueError(f"n: expected >= 0, got {n}")
        c = self.coords
        if self.kind == "rect":
            return np.stack([rng.uniform(c[0], c[2], n), rng.uniform(c[1], c[3], n)], 1)
        if self.kind == "circle":
            r = c[2] * np.sqrt(rng.uniform(0.0, 1.0, n))
            a = rng.uniform(0.0, 2 * np.pi, n)
            return np.stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a)], 1)
        if self.kind == "point":
            return np.tile(np.array(c, dtype=np.float64), (n, 1))
        x0, y0, x1, y1 = self.bbox
        accept = max(self.area / ((x1 - x0) * (y1 - y0)), 1e-6)
        got: list[np.ndarray] = []
        have = 0
        while have < n:
            m = int(math.ceil((n - have) / accept * 1.2)) + 8
            cand = np.stack([rng.uniform(x0, x1, m), rng.uniform(y0, y1, m)], 1)
            cand = cand[point_in_polygon(cand, self.vertices)]
            got.append(cand)
            have += len(cand)
        return np.concatenate(got)[:n] if got else np.zeros((0, 2))
