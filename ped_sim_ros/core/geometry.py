"""Geometry of a world: areas, wall segments and occupancy grids (Nav2 maps). Pure numpy.

Everything here is plain numpy (no ROS, no numba) and works on arrays of points of shape
(N, 2). It is what scenario files are made of:

``Area``
    Where walkers start and where they go: ``rect`` [x0, y0, x1, y1], ``circle``
    [x, y, r], ``point`` [x, y] (radius 0; arrival tolerance is the caller's
    ``goal_radius``) or ``polygon`` [[x, y], ...] (simple, any orientation). Each can
    test containment, sample uniformly inside, and project points onto itself.

Wall helpers
    Borders are straight segments stored as rows ``x0, y0, x1, y1`` (an (M, 4) array):
    ``polyline_segments`` (open wall lines), ``polygon_segments`` (closed obstacle
    outlines), ``segments_intersect`` (does a move cross a wall), ``point_in_polygon``
    and ``nearest_on_segments``.

``OccupancyMap`` and ``load_nav2_map`` / ``save_nav2_map``
    A grid in the convention of nav_msgs/OccupancyGrid: ``data[row, col]`` int8 with
    100 occupied, 0 free, -1 unknown; row 0 is the *bottom* row (y = origin y), so
    ``data.ravel()`` is exactly ``OccupancyGrid.data``. Maps are read from and written
    to the map_server format (a YAML file next to a PGM/PNG image), following the rules
    of ros-navigation/navigation2 ``nav2_map_server/src/map_io.cpp`` (see
    ``load_nav2_map``). Rotated maps (origin yaw != 0) are refused.

Errors in specifications raise ``SpecError`` (a ValueError) whose text is
``field: expected ..., got ...``, the format of ``core.params``; the scenario loader
prefixes it with the file and the field path.
"""
from __future__ import annotations

import math
import re
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

AREA_KINDS = ("rect", "circle", "point", "polygon")

#: Cell values of nav_msgs/OccupancyGrid (nav2_util/occ_grid_values.hpp).
FREE, OCCUPIED, UNKNOWN = 0, 100, -1

#: Default cell value from which a cell blocks walkers. Trinary maps only hold 0, 100
#: and -1, so any value in 1..100 gives the same walls; for ``scale`` maps a cell counts
#: as a wall from half-way between the free and the occupied threshold [P].
BLOCK_THRESHOLD = 50


# --------------------------------------------------------------------------- errors
def show(value, limit: int = 60) -> str:
    """Short YAML-like rendering of a value for error messages (one line)."""
    if value is None:
        text = "null"
    elif isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, str):
        text = repr(value)
    elif isinstance(value, float):
        if math.isnan(value):
            text = ".nan"
        elif math.isinf(value):
            text = ".inf" if value > 0 else "-.inf"
        else:
            text = repr(float(value))
    elif isinstance(value, dict):
        text = "{" + ", ".join(f"{k}: {show(v, limit)}" for k, v in value.items()) + "}"
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(show(v, limit) for v in value) + "]"
    elif isinstance(value, np.ndarray):
        text = show(value.tolist(), limit)
    else:
        text = repr(value)
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def kind_of(value) -> str:
    """Name of a value's YAML type for messages: 'a list', 'a string', ..."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, np.integer)):
        return "an integer"
    if isinstance(value, (float, np.floating)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return "a list"
    return type(value).__name__


class SpecError(ValueError):
    """A bad specification: ``field: expected ..., got ...`` (field may be empty)."""

    def __init__(self, field: str, expected: str, got: str):
        self.field = field
        self.expected = expected
        self.got = got
        head = f"{field}: " if field else ""
        super().__init__(f"{head}{expected}, got {got}")


def is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def parse_numbers(value, n: int | None, field: str, names: str) -> list[float]:
    """A list of ``n`` finite numbers (any length if n is None), else SpecError.
    ``names`` shows the expected shape, e.g. ``[x0, y0, x1, y1]``."""
    what = f"{n} numbers {names}" if n is not None else f"numbers {names}"
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise SpecError(field, f"expected {what}", f"{kind_of(value)} {show(value)}")
    value = list(value)
    if n is not None and len(value) != n:
        raise SpecError(field, f"expected {what}", f"{len(value)} values {show(value)}")
    if not all(is_number(v) for v in value):
        raise SpecError(field, f"expected {what}", show(value))
    out = [float(v) for v in value]
    if not all(math.isfinite(v) for v in out):
        raise SpecError(field, f"expected finite {what}", show(value))
    return out


def parse_points(value, field: str, min_points: int, what: str) -> np.ndarray:
    """A list of [x, y] pairs (at least ``min_points``) as a float (k, 2) array."""
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) < min_points:
        n = len(value) if isinstance(value, (list, tuple, np.ndarray)) else None
        got = (f"{kind_of(value)} {show(value)}" if n is None
               else f"{n} point{'' if n == 1 else 's'} {show(value)}")
        raise SpecError(field, f"expected {what}", got)
    pts = []
    for i, p in enumerate(value):
        pts.append(parse_numbers(p, 2, f"{field}[{i}]" if field else f"[{i}]", "[x, y]"))
    return np.asarray(pts, dtype=np.float64).reshape(-1, 2)


# --------------------------------------------------------------------------- segments
def _as_points(points) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 1:
        p = p.reshape(1, -1)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points: expected an array of shape (N, 2), got shape {p.shape}")
    return p


def polyline_segments(points) -> np.ndarray:
    """Segments (k-1, 4) of an open polyline through k points, rows x0, y0, x1, y1."""
    p = _as_points(points)
    if len(p) < 2:
        return np.zeros((0, 4))
    return np.hstack([p[:-1], p[1:]])


def polygon_segments(points) -> np.ndarray:
    """Segments (k, 4) of the closed outline of a polygon (the last vertex joins the
    first; a repeated closing vertex is not doubled)."""
    p = _as_points(points)
    if len(p) >= 2 and np.array_equal(p[0], p[-1]):
        p = p[:-1]
    if len(p) < 2:
        return np.zeros((0, 4))
    return np.hstack([p, np.roll(p, -1, axis=0)])


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def segments_intersect(p0, p1, segs, chunk: int = 1 << 22) -> np.ndarray:
    """Does the move p0 -> p1 touch any of the segments ``segs`` (M, 4)?

    ``p0``, ``p1``: (2,) or (N, 2). Returns bool (N,). The test is closed: touching a
    segment, ending on it, or running along it (collinear overlap) counts. Orientation
    signs of both segments' end points plus a bounding-box overlap test, which also
    settles the collinear and degenerate (zero-length) cases exactly.
    """
    a = _as_points(p0)
    b = _as_points(p1)
    if len(a) != len(b):
        a, b = np.broadcast_arrays(a, b)
    s = np.asarray(segs, dtype=np.float64).reshape(-1, 4)
    n = len(a)
    out = np.zeros(n, dtype=bool)
    if n == 0 or len(s) == 0:
        return out
    cx, cy, dx, dy = (s[:, k][None, :] for k in range(4))
    step = max(1, chunk // max(len(s), 1))
    for lo in range(0, n, step):
        ax, ay = a[lo:lo + step, 0:1], a[lo:lo + step, 1:2]
        bx, by = b[lo:lo + step, 0:1], b[lo:lo + step, 1:2]
        o1 = _cross(bx - ax, by - ay, cx - ax, cy - ay)
        o2 = _cross(bx - ax, by - ay, dx - ax, dy - ay)
        o3 = _cross(dx - cx, dy - cy, ax - cx, ay - cy)
        o4 = _cross(dx - cx, dy - cy, bx - cx, by - cy)
        straddle = (np.sign(o1) * np.sign(o2) <= 0) & (np.sign(o3) * np.sign(o4) <= 0)
        boxes = ((np.minimum(ax, bx) <= np.maximum(cx, dx))
                 & (np.minimum(cx, dx) <= np.maximum(ax, bx))
                 & (np.minimum(ay, by) <= np.maximum(cy, dy))
                 & (np.minimum(cy, dy) <= np.maximum(ay, by)))
        out[lo:lo + step] = np.any(straddle & boxes, axis=1)
    return out


def nearest_on_segments(points, segs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each point the nearest point of any segment: (nearest (N, 2), distance (N,),
    segment index (N,)). With no segments the distance is +inf and the index -1."""
    p = _as_points(points)
    s = np.asarray(segs, dtype=np.float64).reshape(-1, 4)
    if len(s) == 0:
        return p.copy(), np.full(len(p), np.inf), np.full(len(p), -1, dtype=np.int64)
    x0, y0 = s[:, 0][None, :], s[:, 1][None, :]
    ux, uy = (s[:, 2] - s[:, 0])[None, :], (s[:, 3] - s[:, 1])[None, :]
    l2 = ux * ux + uy * uy
    px, py = p[:, 0:1], p[:, 1:2]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(l2 > 0, ((px - x0) * ux + (py - y0) * uy) / np.where(l2 > 0, l2, 1), 0.0)
    t = np.clip(t, 0.0, 1.0)
    qx, qy = x0 + t * ux, y0 + t * uy
    d2 = (px - qx) ** 2 + (py - qy) ** 2
    k = np.argmin(d2, axis=1)
    rows = np.arange(len(p))
    q = np.stack([qx[rows, k], qy[rows, k]], axis=1)
    return q, np.sqrt(d2[rows, k]), k


def point_in_polygon(points, polygon) -> np.ndarray:
    """Even-odd (crossing number) test, bool (N,). Points exactly on an edge may fall
    either way; ``Area.contains`` adds the boundary explicitly."""
    p = _as_points(points)
    v = _as_points(polygon)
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
    v = _as_points(polygon)
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def polygon_self_crossing(polygon) -> tuple[int, int] | None:
    """First pair of non-adjacent edges that touch (i, j), or None for a simple polygon."""
    segs = polygon_segments(polygon)
    k = len(segs)
    for i in range(k):
        for j in range(i + 2, k):
            if i == 0 and j == k - 1:
                continue  # adjacent through the closing vertex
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
        p = _as_points(points)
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
        p = _as_points(points)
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
        p = _as_points(points)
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


# --------------------------------------------------------------------------- maps
class MapError(ValueError):
    """A Nav2 map that cannot be read: ``<file>: <field>: expected ..., got ...``."""

    def __init__(self, file, field: str, expected: str, got: str):
        self.file = str(file)
        self.field = field
        self.expected = expected
        self.got = got
        head = f"{field}: " if field else ""
        super().__init__(f"{self.file}: {head}{expected}, got {got}")


@dataclass(eq=False)
class OccupancyMap:
    """An occupancy grid with the semantics of nav_msgs/OccupancyGrid.

    ``data`` int8 (H, W): 100 occupied, 0 free, -1 unknown (1..99 from ``scale`` maps).
    ``data[iy, ix]`` is the cell whose lower-left corner is
    ``origin + (ix, iy) * resolution``; row 0 is the bottom row. ``origin`` is
    (x, y, yaw) of that corner in the world frame; yaw must be 0 (rotated maps are
    not supported: rotate the image instead).
    """

    data: np.ndarray
    resolution: float
    origin: tuple = (0.0, 0.0, 0.0)
    source: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        d = np.asarray(self.data)
        if d.ndim != 2 or d.shape[0] < 1 or d.shape[1] < 1:
            raise ValueError(f"data: expected a non-empty 2-D grid, got shape {d.shape}")
        if not np.issubdtype(d.dtype, np.integer):
            raise ValueError(f"data: expected integer cell values, got dtype {d.dtype}")
        if d.min() < -1 or d.max() > 100:
            raise ValueError("data: expected cell values in -1..100, got "
                             f"{int(d.min())}..{int(d.max())}")
        self.data = np.ascontiguousarray(d, dtype=np.int8)
        if not (is_number(self.resolution) and math.isfinite(self.resolution)
                and self.resolution > 0):
            raise ValueError(f"resolution: expected a number > 0 (m/cell), "
                             f"got {show(self.resolution)}")
        self.resolution = float(self.resolution)
        o = list(self.origin)
        if len(o) == 2:
            o.append(0.0)
        o = parse_numbers(o, 3, "origin", "[x, y, yaw]")
        if o[2] != 0.0:
            raise ValueError(f"origin: expected yaw 0 (rotated maps are not supported; "
                             f"rotate the image instead), got yaw {o[2]!r}")
        self.origin = tuple(o)

    @property
    def height(self) -> int:
        return self.data.shape[0]

    @property
    def width(self) -> int:
        return self.data.shape[1]

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the whole grid in the world frame."""
        ox, oy, _ = self.origin
        return (ox, oy, ox + self.width * self.resolution, oy + self.height * self.resolution)

    def world_to_cell(self, points) -> np.ndarray:
        """int64 (N, 2) cell indices (ix, iy) = (column, row) of world points, like
        Nav2's worldToMap; use ``data[iy, ix]``. Points outside give indices outside
        0..W-1 / 0..H-1 (see ``in_grid``)."""
        p = _as_points(points)
        ox, oy, _ = self.origin
        return np.floor((p - np.array([ox, oy])) / self.resolution).astype(np.int64)

    def in_grid(self, cells) -> np.ndarray:
        c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        return (c[:, 0] >= 0) & (c[:, 0] < self.width) & (c[:, 1] >= 0) & (c[:, 1] < self.height)

    def cell_center(self, cells) -> np.ndarray:
        """(N, 2) world coordinates of the centres of cells (ix, iy)."""
        c = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        ox, oy, _ = self.origin
        return np.array([ox, oy]) + (c + 0.5) * self.resolution

    def occupied_mask(self, threshold: int = BLOCK_THRESHOLD,
                      unknown_blocked: bool = True) -> np.ndarray:
        """bool (H, W): cells walkers cannot enter: value >= threshold, and unknown
        cells (-1) unless ``unknown_blocked`` is False. Row 0 is the bottom row."""
        m = self.data >= threshold
        if unknown_blocked:
            m |= self.data < 0
        return m

    def blocked_at(self, points, threshold: int = BLOCK_THRESHOLD,
                   unknown_blocked: bool = True, outside_blocked: bool = False) -> np.ndarray:
        """bool (N,): is the cell under each point blocked (see ``occupied_mask``)?
        Points outside the grid give ``outside_blocked``."""
        c = self.world_to_cell(points)
        ok = self.in_grid(c)
        out = np.full(len(c), bool(outside_blocked))
        mask = self.occupied_mask(threshold, unknown_blocked)
        out[ok] = mask[c[ok, 1], c[ok, 0]]
        return out

    def value_at(self, points) -> np.ndarray:
        """int8 (N,) cell values under points; -1 (unknown) outside the grid."""
        c = self.world_to_cell(points)
        ok = self.in_grid(c)
        out = np.full(len(c), UNKNOWN, dtype=np.int8)
        out[ok] = self.data[c[ok, 1], c[ok, 0]]
        return out

    @classmethod
    def from_geometry(cls, bounds, resolution: float, segments=None, polygons=(),
                      base: "OccupancyMap | None" = None) -> "OccupancyMap":
        """Rasterise walls (segments (M, 4)) and filled polygons into a trinary grid
        covering ``bounds`` (free elsewhere), e.g. for a ROS ``map`` topic. A ``base``
        map's blocked cells are copied in. Every cell a segment passes through is
        occupied (segments are walked in steps of a quarter cell)."""
        xmin, ymin, xmax, ymax = map(float, bounds)
        w = max(1, int(math.ceil((xmax - xmin) / resolution - 1e-9)))
        h = max(1, int(math.ceil((ymax - ymin) / resolution - 1e-9)))
        grid = cls(np.zeros((h, w), dtype=np.int8), resolution, (xmin, ymin, 0.0))
        data = grid.data
        if segments is not None and len(segments):
            s = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
            length = np.hypot(s[:, 2] - s[:, 0], s[:, 3] - s[:, 1])
            steps = np.maximum(1, np.ceil(length / (resolution / 4)).astype(int))
            t = np.concatenate([np.linspace(0.0, 1.0, k + 1) for k in steps])
            rep = np.repeat(np.arange(len(s)), steps + 1)
            pts = s[rep, :2] + t[:, None] * (s[rep, 2:] - s[rep, :2])
            c = grid.world_to_cell(pts)
            ok = grid.in_grid(c)
            data[c[ok, 1], c[ok, 0]] = OCCUPIED
        if len(polygons):
            iy, ix = np.mgrid[0:h, 0:w]
            centres = grid.cell_center(np.stack([ix.ravel(), iy.ravel()], 1))
            for poly in polygons:
                data.ravel()[point_in_polygon(centres, poly)] = OCCUPIED
        if base is not None:
            iy, ix = np.mgrid[0:h, 0:w]
            centres = grid.cell_center(np.stack([ix.ravel(), iy.ravel()], 1))
            v = base.value_at(centres)
            inside = base.in_grid(base.world_to_cell(centres))
            flat = data.ravel()
            flat[inside & (v >= BLOCK_THRESHOLD)] = OCCUPIED
            flat[inside & (v < 0) & (flat == FREE)] = UNKNOWN
        return grid


# --------------------------------------------------------------------------- images
def _read_netpbm(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """PGM/PPM reader (P2, P5 gray; P3, P6 colour), 8- or 16-bit. Returns
    (gray uint8 (H, W) in image order, top row first; None: netpbm has no alpha)."""
    raw = path.read_bytes()
    magic = raw[:2]
    if magic not in (b"P2", b"P5", b"P3", b"P6"):
        raise ValueError(f"expected a PGM/PPM file (P2, P3, P5 or P6), got magic {magic!r}")
    # header: magic, width, height, maxval, separated by whitespace and # comments
    fields: list[int] = []
    i = 2
    n = len(raw)
    while len(fields) < 3:
        while i < n and raw[i:i + 1].isspace():
            i += 1
        if i < n and raw[i:i + 1] == b"#":
            while i < n and raw[i:i + 1] not in (b"\n", b"\r"):
                i += 1
            continue
        j = i
        while j < n and raw[j:j + 1].isdigit():
            j += 1
        if j == i:
            raise ValueError(f"expected width, height and maxval in the header, got "
                             f"{raw[i:i + 10]!r} at byte {i}")
        fields.append(int(raw[i:j]))
        i = j
    w, h, maxval = fields
    if w < 1 or h < 1 or not 1 <= maxval <= 65535:
        raise ValueError(f"expected width, height >= 1 and 1 <= maxval <= 65535, got "
                         f"{w} x {h}, maxval {maxval}")
    channels = 3 if magic in (b"P3", b"P6") else 1
    count = w * h * channels
    if magic in (b"P5", b"P6"):
        i += 1  # exactly one whitespace byte after maxval
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype("u1")
        need = count * dtype.itemsize
        if len(raw) - i < need:
            raise ValueError(f"expected {need} bytes of pixels for {w} x {h}, got "
                             f"{len(raw) - i}")
        pix = np.frombuffer(raw, dtype=dtype, count=count, offset=i).astype(np.int64)
    else:
        body = b" ".join(line.split(b"#")[0] for line in raw[i:].splitlines())
        pix = np.array(body.split(), dtype=np.int64)
        if len(pix) < count:
            raise ValueError(f"expected {count} pixel values for {w} x {h}, got {len(pix)}")
        pix = pix[:count]
    if pix.max(initial=0) > maxval:
        raise ValueError(f"expected pixel values <= maxval {maxval}, got {int(pix.max())}")
    if maxval != 255:  # scale to 8 bits as the image library does before map_io reads it
        pix = np.floor(pix * 255.0 / maxval + 0.5).astype(np.int64)
    pix = pix.reshape(h, w, channels)
    gray = pix[..., 0] if channels == 1 else _luma(pix)
    return gray.astype(np.uint8), None


def _luma(rgb: np.ndarray) -> np.ndarray:
    """Rec. 601 luma of 8-bit RGB with GraphicsMagick's integer weights
    (9798 R + 19235 G + 3735 B) / 32768: exact for grey pixels (R = G = B)."""
    rgb = rgb.astype(np.int64)
    return (9798 * rgb[..., 0] + 19235 * rgb[..., 1] + 3735 * rgb[..., 2]) // 32768


def _read_other(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """PNG, BMP, ... through Pillow (matplotlib's own image dependency)."""
    from PIL import Image  # lazy: only needed for non-netpbm maps

    with Image.open(path) as im:
        im.load()
        if im.mode == "P":
            im = im.convert("RGBA" if "transparency" in im.info else "RGB")
        if im.mode in ("I;16", "I;16B", "I;16L", "I"):
            a = np.asarray(im, dtype=np.float64)
            top = 65535.0 if a.max(initial=0) > 255 or im.mode.startswith("I;16") else 255.0
            return np.floor(a * 255.0 / top + 0.5).astype(np.uint8), None
        if im.mode in ("1", "F", "CMYK", "YCbCr", "HSV", "LAB"):
            im = im.convert("L")
        a = np.asarray(im)
        if im.mode == "L":
            return a.astype(np.uint8), None
        if im.mode == "LA":
            return a[..., 0].astype(np.uint8), a[..., 1].astype(np.uint8)
        if im.mode == "RGB":
            return _luma(a).astype(np.uint8), None
        if im.mode == "RGBA":
            return _luma(a[..., :3]).astype(np.uint8), a[..., 3].astype(np.uint8)
        im = im.convert("RGBA")
        a = np.asarray(im)
        return _luma(a[..., :3]).astype(np.uint8), a[..., 3].astype(np.uint8)


def read_map_image(path) -> tuple[np.ndarray, np.ndarray | None]:
    """(gray uint8 (H, W), alpha uint8 (H, W) or None), top image row first."""
    path = Path(path)
    with open(path, "rb") as f:
        magic = f.read(2)
    if magic in (b"P2", b"P5", b"P3", b"P6"):
        return _read_netpbm(path)
    return _read_other(path)


def image_to_occupancy(gray: np.ndarray, alpha: np.ndarray | None, mode: str, negate: bool,
                       occupied_thresh: float, free_thresh: float) -> np.ndarray:
    """map_server's pixel rules (Jazzy map_io.cpp ``loadMapFromFile``), image order.

    trinary/scale: p = 1 - v/255 (or v/255 with negate), computed in float32 as the
    C++ (Eigen) code does; p >= occupied_thresh -> 100, p <= free_thresh -> 0 (free
    wins if both), else -1 (trinary) or round((p - free)/(occ - free) * 100) (scale);
    any pixel with alpha < 255 -> -1. raw: the 8-bit value itself if 0..100, else -1,
    alpha ignored.
    """
    g = np.asarray(gray, dtype=np.uint8)
    if mode == "raw":
        out = g.astype(np.int16)
        out[out > OCCUPIED] = UNKNOWN
        return out.astype(np.int8)
    f32 = np.float32
    norm = g.astype(f32) / f32(255.0)
    occ = norm if negate else f32(1.0) - norm
    occ_t, free_t = f32(occupied_thresh), f32(free_thresh)
    out = np.full(g.shape, UNKNOWN, dtype=np.int8)
    out[occ >= occ_t] = OCCUPIED
    out[occ <= free_t] = FREE
    if mode == "scale":
        between = (occ > free_t) & (occ < occ_t)
        if between.any():
            scaled = (occ - free_t) / (occ_t - free_t) * f32(100.0)
            rounded = np.where(scaled >= 0, np.floor(scaled + f32(0.5)),
                               np.ceil(scaled - f32(0.5)))  # std::round: half away from 0
            out[between] = rounded[between].astype(np.int8)
    if alpha is not None:
        out[np.asarray(alpha) < 255] = UNKNOWN
    return out


_MAP_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")


_YAML12 = None


def yaml12_loader():
    """A SafeLoader that also reads YAML 1.2 floats without a dot, such as ``1e-05``.

    PyYAML follows YAML 1.1, where ``1e-05`` is a string; yaml-cpp (map_server) and
    most writers treat it as a number, so a map file written elsewhere must load.
    Built on first use (yaml loads lazily)."""
    global _YAML12
    if _YAML12 is None:
        import yaml

        class Yaml12FloatLoader(yaml.SafeLoader):
            pass
        Yaml12FloatLoader.add_implicit_resolver(
            "tag:yaml.org,2002:float",
            re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
            list("-+0123456789"))
        _YAML12 = Yaml12FloatLoader
    return _YAML12


def _yaml_float(v) -> str:
    """repr of a float that every YAML reader parses as a float (``1.0e-05``)."""
    text = repr(float(v))
    mant, _, exp = text.partition("e")
    if exp and "." not in mant:
        text = f"{mant}.0e{exp}"
    return text


def load_nav2_map(yaml_path) -> OccupancyMap:
    """Read a map_server map (YAML + image) exactly as Nav2's map_server does.

    Source: ros-navigation/navigation2, branch jazzy, ``nav2_map_server/src/map_io.cpp``
    (``loadMapYaml`` and ``loadMapFromFile``; Eigen version since nav2 1.3.7, May 2025):

    * YAML keys ``image`` (relative to the YAML file's directory unless absolute),
      ``resolution``, ``origin`` (3 values x, y, yaw), ``free_thresh``,
      ``occupied_thresh``, ``negate`` (int or bool) are required; ``mode`` is optional,
      ``trinary`` (default), ``scale`` or ``raw``, case-insensitive. Other keys are
      ignored, as map_server does.
    * The image is reduced to 8-bit grey (colour: Rec. 601 luma). Image row 0 is the
      top of the map; the grid is flipped so that data row 0 is the bottom row.
    * Pixel rules: see ``image_to_occupancy``. Older map_server versions (Humble and
      Jazzy before 1.3.7) used strict comparisons (p > occupied_thresh, p <
      free_thresh) and averaged alpha into trinary pixels; the results differ only for
      pixels exactly on a threshold or partially transparent.

    We add one restriction: origin yaw must be 0. Errors raise MapError naming the file.
    Images: PGM (P5 binary and P2 ASCII, 8/16-bit) with our own reader; PNG and other
    formats through Pillow (matplotlib's image dependency).
    """
    import yaml

    yaml_path = Path(yaml_path)
    if not yaml_path.is_file():
        raise MapError(yaml_path, "", "expected an existing Nav2 map YAML file",
                       "no such file")
    try:
        doc = yaml.load(yaml_path.read_text(), Loader=yaml12_loader())  # noqa: S506
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise MapError(yaml_path, "", "expected valid YAML",
                       f"{getattr(e, 'problem', None) or 'a parse error'}{where}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise MapError(yaml_path, "", "expected a readable text file", str(e)) from None
    if not isinstance(doc, dict):
        raise MapError(yaml_path, "", "expected a mapping with keys " + ", ".join(_MAP_KEYS),
                       f"{kind_of(doc)}")
    missing = [k for k in _MAP_KEYS if k not in doc]
    if missing:
        raise MapError(yaml_path, missing[0], "expected a value (map_server requires "
                       + ", ".join(_MAP_KEYS) + ")", "no such key")
    image = doc["image"]
    if not isinstance(image, str) or not image:
        raise MapError(yaml_path, "image", "expected a non-empty image file name",
                       show(image))

    def num(key, lo=None, lo_open=False):
        v = doc[key]
        if not is_number(v) or not math.isfinite(float(v)):
            raise MapError(yaml_path, key, "expected a finite number", show(v))
        v = float(v)
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise MapError(yaml_path, key, f"expected a number {'>' if lo_open else '>='} {lo}",
                           show(v))
        return v

    resolution = num("resolution", 0.0, lo_open=True)
    occupied_thresh = num("occupied_thresh")
    free_thresh = num("free_thresh")
    origin = doc["origin"]
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise MapError(yaml_path, "origin", "expected 3 values [x, y, yaw]", show(origin))
    try:
        origin = parse_numbers(origin, 3, "origin", "[x, y, yaw]")
    except SpecError as e:
        raise MapError(yaml_path, "origin", e.expected, e.got) from None
    if origin[2] != 0.0:
        raise MapError(yaml_path, "origin", "expected yaw 0 (rotated maps are not supported;"
                       " rotate the image instead)", f"yaw {origin[2]!r}")
    negate = doc["negate"]
    if isinstance(negate, bool):
        negate = bool(negate)
    elif isinstance(negate, int):
        negate = negate != 0
    else:
        raise MapError(yaml_path, "negate", "expected 0, 1, true or false", show(negate))
    mode = doc.get("mode", "trinary")
    if not isinstance(mode, str) or mode.lower() not in ("trinary", "scale", "raw"):
        raise MapError(yaml_path, "mode", "expected trinary, scale or raw", show(mode))
    mode = mode.lower()

    img_path = Path(image) if os.path.isabs(image) else yaml_path.parent / image
    if not img_path.is_file():
        raise MapError(yaml_path, "image", "expected an existing image file",
                       f"{show(image)} (no such file {img_path})")
    try:
        gray, alpha = read_map_image(img_path)
    except Exception as e:  # any decoder failure is a malformed map
        raise MapError(yaml_path, "image", f"expected a readable map image ({img_path.name})",
                       str(e).splitlines()[0] if str(e) else type(e).__name__) from None
    cells = image_to_occupancy(gray, alpha, mode, negate, occupied_thresh, free_thresh)
    return OccupancyMap(np.flipud(cells).copy(), resolution, tuple(origin),
                        source=str(yaml_path))


def _write_pgm(path: Path, pixels: np.ndarray) -> None:
    pixels = np.asarray(pixels, dtype=np.uint8)
    h, w = pixels.shape
    with open(path, "wb") as f:
        f.write(f"P5\n# written by ped_sim_ros\n{w} {h}\n255\n".encode())
        f.write(pixels.tobytes())


def save_nav2_map(grid: OccupancyMap, yaml_path, mode: str = "trinary",
                  free_thresh: float = 0.25, occupied_thresh: float = 0.65,
                  image: str | None = None) -> Path:
    """Write ``grid`` as map_saver does (map_io.cpp ``tryWriteMapToFile``): an 8-bit
    PGM (top image row = top of the map) and a YAML beside it. Returns the YAML path.

    trinary: cells <= rint(100 free_thresh) -> 254, >= rint(100 occupied_thresh) -> 0,
    else and unknown -> 205; the YAML then carries the fixed thresholds 0.65 / 0.196
    that separate exactly those three pixel values (as map_saver writes since nav2
    #5278). raw: the cell value (0..100), unknown -> 255. (``scale`` needs an alpha
    channel, which PGM lacks: not offered.) ``image`` defaults to ``<yaml stem>.pgm``.
    """
    if mode not in ("trinary", "raw"):
        raise ValueError(f"mode: expected trinary or raw (PGM has no alpha for scale), "
                         f"got {mode!r}")
    if not (0.0 <= free_thresh < occupied_thresh <= 1.0):
        raise ValueError(f"free_thresh, occupied_thresh: expected 0 <= free < occupied <= 1,"
                         f" got {free_thresh}, {occupied_thresh}")
    yaml_path = Path(yaml_path)
    image = image or yaml_path.with_suffix(".pgm").name
    d = np.flipud(grid.data).astype(np.int16)
    unknown = (d < 0) | (d > 100)
    if mode == "trinary":
        free_i, occ_i = int(round(free_thresh * 100)), int(round(occupied_thresh * 100))
        pix = np.full(d.shape, 205, dtype=np.uint8)
        pix[~unknown & (d <= free_i)] = 254
        pix[~unknown & (d >= occ_i)] = 0
        thresholds = (0.65, 0.196)
    else:
        pix = np.where(unknown, 255, d).astype(np.uint8)
        thresholds = (occupied_thresh, free_thresh)
    yaml_path.parent.mkdir(parents=True, exist_ok=True)
    _write_pgm(yaml_path.parent / image, pix)
    ox, oy, yaw = grid.origin
    yaml_path.write_text(
        f"image: {image}\n"
        f"mode: {mode}\n"
        f"resolution: {grid.resolution!r}\n"
        f"origin: [{_yaml_float(ox)}, {_yaml_float(oy)}, {_yaml_float(yaw)}]\n"
        f"negate: 0\n"
        f"occupied_thresh: {thresholds[0]!r}\n"
        f"free_thresh: {thresholds[1]!r}\n")
    return yaml_path
