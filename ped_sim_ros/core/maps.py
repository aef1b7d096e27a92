"""Occupancy grids (nav_msgs/OccupancyGrid).

``OccupancyMap``
    A grid in the convention of nav_msgs/OccupancyGrid: ``data[row, col]`` int8 with
    100 occupied, 0 free, -1 unknown; row 0 is the *bottom* row (y = origin y), so
    ``data.ravel()`` is exactly ``OccupancyGrid.data``.
``MapError``
    A map that cannot be built or read (``<file>: <field>: expected ..., got ...``).

Nav2 map files (map_server YAML + image) are read and written by
``scenario/nav2_map.py``, which holds the bounds every input file obeys.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .geometry import point_in_polygon
from .space import as_points
from .spec import is_number, parse_numbers, show

#: Cell values of nav_msgs/OccupancyGrid (nav2_util/occ_grid_values.hpp).
FREE, OCCUPIED, UNKNOWN = 0, 100, -1

#: Default cell value from which a cell blocks walkers. Trinary maps only hold 0, 100
#: and -1, so any value in 1..100 gives the same walls; for ``scale`` maps a cell counts
#: as a wall from half-way between the free and the occupied threshold [P].
BLOCK_THRESHOLD = 50


# --------------------------------------------------------------------------- grids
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
    #: the image file it was read from (with ``source``, its YAML), if any
    image: str | None = field(default=None, compare=False)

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
        p = as_points(points)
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

    def outline_edges(self, threshold: int = BLOCK_THRESHOLD) -> int:
        """Cell edges between a blocked and a free cell, or between a blocked cell and
        the outside: at least as many as the segments of its outline
        (core.borders.grid_outline_segments merges edges into straight runs), counted
        in row blocks without a mask of the whole grid."""
        h, w = self.data.shape
        edges = 0
        prev = None
        for r0, r1 in _row_blocks(0, h, w):
            block = self.data[r0:r1]
            m = (block >= threshold) | (block < 0)      # as occupied_mask
            edges += int(np.count_nonzero(m[:, 1:] != m[:, :-1]))
            edges += int(np.count_nonzero(m[:, 0])) + int(np.count_nonzero(m[:, -1]))
            edges += int(np.count_nonzero(m[1:] != m[:-1]))
            top = np.zeros(w, bool) if prev is None else prev
            edges += int(np.count_nonzero(m[0] != top))
            prev = m[-1].copy()
        if prev is not None:
            edges += int(np.count_nonzero(prev))
        return edges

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
        for poly in polygons:
            # only the cells of the polygon's bounding box can have their centre in it
            p = np.asarray(poly, dtype=np.float64)
            c0 = grid.world_to_cell(p.min(axis=0)[None])[0]
            c1 = grid.world_to_cell(p.max(axis=0)[None])[0]
            x0, x1 = max(int(c0[0]), 0), min(int(c1[0]), w - 1)
            y0, y1 = max(int(c0[1]), 0), min(int(c1[1]), h - 1)
            if x0 > x1 or y0 > y1:
                continue
            for r0, r1 in _row_blocks(y0, y1 + 1, x1 - x0 + 1):
                iy, ix = np.mgrid[r0:r1, x0:x1 + 1]
                centres = grid.cell_center(np.stack([ix.ravel(), iy.ravel()], 1))
                inside = point_in_polygon(centres, poly).reshape(iy.shape)
                data[r0:r1, x0:x1 + 1][inside] = OCCUPIED
        if base is not None:
            for r0, r1 in _row_blocks(0, h, w):
                iy, ix = np.mgrid[r0:r1, 0:w]
                centres = grid.cell_center(np.stack([ix.ravel(), iy.ravel()], 1))
                v = base.value_at(centres)
                inside = base.in_grid(base.world_to_cell(centres))
                flat = data[r0:r1].reshape(-1)      # a view: whole rows are contiguous
                flat[inside & (v >= BLOCK_THRESHOLD)] = OCCUPIED
                flat[inside & (v < 0) & (flat == FREE)] = UNKNOWN
        return grid


#: Cells whose centres from_geometry computes at once (row blocks): 48 bytes each, so
#: a block takes ~50 MB, whatever the size of the grid.
_BLOCK_CELLS = 1_000_000


def _row_blocks(r0: int, r1: int, width: int):
    """(start, stop) row ranges of at most _BLOCK_CELLS cells covering rows r0..r1-1."""
    step = max(1, _BLOCK_CELLS // max(width, 1))
    for r in range(r0, r1, step):
        yield r, min(r + step, r1)
