"""The trajectory table: one row per walker and frame, the frame rate and the geometry.

``Trajectories`` is what every source here produces (an MCAP recording, a headless run)
and every writer consumes (JuPedSim's SQLite format, CSV, PedPy's ``TrajectoryData``):

    frame        int64  frame index, >= 0; frame f is at time t0 + f / frame_rate
    id           int64  walker id (the sim's stable id, the PointCloud2 ``id`` field)
    x, y         float64 position, m
    orientation  float64 heading, rad (0 = +x, counter-clockwise), in (-pi, pi]

plus ``frame_rate`` (frames/s), ``t0`` (s, the sim time of frame 0), ``area`` (the
walkable area as a polygon with holes, ``Polygon``; see ``geometry.walkable_area``)
and ``periodic_x`` ((x0, period) of a corridor that wraps in x, else None).

Periodic corridors
------------------
The simulator wraps x into [x0, x0 + L) (core/sim.py, ``_step_once``), so a walker
leaving at the east end reappears at the west end: its wrapped track jumps by -L.
PedPy's speeds, crossings and N-t curves difference positions between frames and need
continuous tracks, so the writers store **unwrapped** positions by default
(``unwrapped()``): per walker, in frame order, every jump dx between successive rows
is replaced by dx - L round(dx / L), i.e. x_unwrapped = x_wrapped + k L with the
integer k chosen so that successive frames differ by less than L / 2. The first row of
each walker keeps its wrapped x. This is exact as long as no walker moves L / 2 or
more between two stored frames (a walker moves at most max_speed_factor * speed_max *
frame interval, ~3 m/s * 1 s, far below L / 2 >= the interaction reach the simulator
already demands of a periodic corridor). ``wrapped()`` maps back:
x0 + (x - x0) mod L. The walkable area written beside unwrapped positions is the
corridor tile repeated over every period the tracks visit (``walkable_area()``), so
every written position lies in the written geometry.

No ROS import, no pandas here; shapely only inside the ``Polygon`` methods that need it
(imported when called). Nothing here imports the rest of the package: ``geometry``,
the sources and the writers build on this module, never the other way round.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

#: Most rows a table may hold (10,000 walkers for 2,000 frames): ~50 bytes a row in
#: memory and a few times that in SQLite; beyond, record every k-th frame instead.
MAX_ROWS = 20_000_000
#: Bound on coordinates, m: a position beyond is a diverged walker, not a place.
MAX_COORD = 1e7
#: Highest frame rate accepted, frames/s (the sim's step is >= 1 ms).
MAX_FRAME_RATE = 1000.0


class TrajectoryError(ValueError):
    """Unusable trajectory input; ``str`` is one line naming the input and the field."""


class ExportError(OSError):
    """An output that cannot be written (exists, no such directory, not writable);
    ``str`` is one line naming the path."""


@dataclass(frozen=True, eq=False)
class Polygon:
    """A polygon with holes: ``shell`` (k, 2) and ``holes`` [(k_i, 2)], rings given
    open (the closing vertex is not repeated). Plain numpy; ``to_wkt`` gives the
    Well-Known Text JuPedSim and PedPy read, ``to_shapely`` a shapely Polygon."""

    shell: np.ndarray
    holes: tuple = ()

    def __post_init__(self) -> None:
        shell = _ring(self.shell, "shell")
        holes = tuple(_ring(h, f"holes[{i}]") for i, h in enumerate(self.holes))
        object.__setattr__(self, "shell", shell)
        object.__setattr__(self, "holes", holes)

    @classmethod
    def rect(cls, x0: float, y0: float, x1: float, y1: float) -> "Polygon":
        return cls(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float))

    @classmethod
    def from_shapely(cls, poly) -> "Polygon":
        if getattr(poly, "geom_type", None) != "Polygon":
            raise TrajectoryError(f"walkable area: expected one polygon, got "
                                  f"{getattr(poly, 'geom_type', type(poly).__name__)}")
        return cls(np.asarray(poly.exterior.coords)[:-1],
                   tuple(np.asarray(r.coords)[:-1] for r in poly.interiors))

    def to_shapely(self):
        import shapely
        return shapely.Polygon(self.shell, [h for h in self.holes])

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        lo, hi = self.shell.min(0), self.shell.max(0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    @property
    def area(self) -> float:
        return _ring_area(self.shell) - sum(_ring_area(h) for h in self.holes)

    def to_wkt(self) -> str:
        """``POLYGON ((x y, ...), (hole ...))`` with every ring closed, coordinates in
        Python's shortest round-trip form (``repr``), so that the text reads back to
        the same doubles."""
        def ring(r):
            pts = np.vstack([r, r[:1]])
            return "(" + ", ".join(f"{float(x)!r} {float(y)!r}" for x, y in pts) + ")"
        return "POLYGON (" + ", ".join(ring(r) for r in (self.shell, *self.holes)) + ")"

    def translated(self, dx: float) -> "Polygon":
        d = np.array([dx, 0.0])
        return Polygon(self.shell + d, tuple(h + d for h in self.holes))

    def repeated_x(self, period: float, k_lo: int, k_hi: int) -> "Polygon":
        """Union of the polygon shifted by k * period for k = k_lo..k_hi (a periodic
        corridor laid out over the periods unwrapped tracks visit)."""
        if k_hi < k_lo:
            raise TrajectoryError(f"repeated_x: expected k_lo <= k_hi, got {k_lo}, {k_hi}")
        if k_hi - k_lo > 10_000:
            raise TrajectoryError(f"repeated_x: expected at most 10000 periods, got "
                                  f"{k_hi - k_lo + 1}")
        if k_lo == k_hi == 0:
            return self
        import shapely
        parts = [self.translated(k * period).to_shapely() for k in range(k_lo, k_hi + 1)]
        # snap the shared seam edges together (copies meet at x0 + k L exactly up to
        # rounding of the shift)
        u = shapely.union_all(parts)
        if u.geom_type != "Polygon":
            u = shapely.union_all([shapely.set_precision(p, 1e-9) for p in parts])
        # the seams leave collinear vertices on the long edges: drop them
        u = shapely.normalize(shapely.simplify(u, 0.0))
        if u.geom_type != "Polygon":
            raise TrajectoryError("periodic walkable area: copies of the corridor do not "
                                  "join into one polygon (does a wall close the seam?)")
        return Polygon.from_shapely(u)


def _ring(r, name: str) -> np.ndarray:
    a = np.asarray(r, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2:
        raise TrajectoryError(f"walkable area: {name}: expected (k, 2) vertices, "
                              f"got shape {a.shape}")
    if len(a) >= 2 and np.array_equal(a[0], a[-1]):
        a = a[:-1]
    if len(a) < 3 or not np.all(np.isfinite(a)):
        raise TrajectoryError(f"walkable area: {name}: expected >= 3 finite vertices, "
                              f"got {len(a)}")
    return np.ascontiguousarray(a)


def _ring_area(r: np.ndarray) -> float:
    x, y = r[:, 0], r[:, 1]
    return abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))) / 2.0


@dataclass
class Trajectories:
    """Rows (frame, id, x, y, orientation), sorted by frame then id; see the module
    docstring. Construct with keyword arguments; every field is checked."""

    frame: np.ndarray
    id: np.ndarray
    x: np.ndarray
    y: np.ndarray
    orientation: np.ndarray
    frame_rate: float
    t0: float = 0.0
    area: Polygon | None = None
    periodic_x: tuple | None = None      # (x0, period) or None
    is_unwrapped: bool = False
    source: str = ""                     # where the rows came from, for messages
    notes: dict = field(default_factory=dict)  # free text kept in the outputs' metadata

    def __post_init__(self) -> None:
        what = self.source or "trajectories"
        n = np.asarray(self.frame).shape[0] if np.ndim(self.frame) == 1 else -1
        if n < 0:
            raise TrajectoryError(f"{what}: frame: expected a 1-D array")
        if n > MAX_ROWS:
            raise TrajectoryError(f"{what}: expected at most {MAX_ROWS} rows, got {n} "
                                  "(store every k-th frame)")
        self.frame = _ints(self.frame, n, "frame", what)
        self.id = _ints(self.id, n, "id", what)
        self.x = _floats(self.x, n, "x", what, MAX_COORD)
        self.y = _floats(self.y, n, "y", what, MAX_COORD)
        self.orientation = _floats(self.orientation, n, "orientation", what, 4 * math.pi)
        o = self.orientation
        out = (o > math.pi) | (o <= -math.pi)
        if out.any():   # into (-pi, pi]; values already there are kept bit for bit
            o = o.copy()
            o[out] = np.arctan2(np.sin(o[out]), np.cos(o[out]))
            self.orientation = o
        fr = self.frame_rate
        if not (isinstance(fr, (int, float, np.number)) and math.isfinite(fr)
                and 0 < fr <= MAX_FRAME_RATE):
            raise TrajectoryError(f"{what}: frame_rate: expected a number in "
                                  f"(0, {MAX_FRAME_RATE:g}] frames/s, got {fr!r}")
        self.frame_rate = float(fr)
        if not math.isfinite(float(self.t0)):
            raise TrajectoryError(f"{what}: t0: expected a finite time, got {self.t0!r}")
        self.t0 = float(self.t0)
        if self.periodic_x is not None:
            x0, period = (float(v) for v in self.periodic_x)
            if not (math.isfinite(x0) and math.isfinite(period) and period > 0):
                raise TrajectoryError(f"{what}: periodic_x: expected (x0, period > 0), "
                                      f"got {self.periodic_x!r}")
            self.periodic_x = (x0, period)
        elif self.is_unwrapped:
            raise TrajectoryError(f"{what}: is_unwrapped: only a periodic table can be "
                                  "unwrapped")
        if self.area is not None and not isinstance(self.area, Polygon):
            raise TrajectoryError(f"{what}: area: expected a Polygon, got "
                                  f"{type(self.area).__name__}")
        order = np.lexsort((self.id, self.frame))
        if n and not np.all(order == np.arange(n)):
            for name in ("frame", "id", "x", "y", "orientation"):
                setattr(self, name, getattr(self, name)[order])
        if n > 1:
            dup = (np.diff(self.frame) == 0) & (np.diff(self.id) == 0)
            if dup.any():
                k = int(np.argmax(dup))
                raise TrajectoryError(f"{what}: expected one row per (frame, id), got "
                                      f"frame {self.frame[k]} id {self.id[k]} twice")

    # ------------------------------------------------------------------ views
    def __len__(self) -> int:
        return int(self.frame.shape[0])

    @property
    def n_frames(self) -> int:
        """Frames from 0 to the last one (frames without walkers count)."""
        return int(self.frame.max()) + 1 if len(self) else 0

    @property
    def ids(self) -> np.ndarray:
        return np.unique(self.id)

    @property
    def time(self) -> np.ndarray:
        """Time of each row, s."""
        return self.t0 + self.frame / self.frame_rate

    def unwrapped(self) -> "Trajectories":
        """The same rows with continuous x in a periodic corridor (module docstring);
        the table itself if it is not periodic or already unwrapped."""
        if self.periodic_x is None or self.is_unwrapped:
            return self
        x = unwrap_x(self.frame, self.id, self.x, self.periodic_x[1])
        return replace(self, x=x, is_unwrapped=True)

    def wrapped(self) -> "Trajectories":
        """x mapped back into [x0, x0 + L) (the simulator's coordinates)."""
        if not self.is_unwrapped:
            return self
        x0, period = self.periodic_x
        return replace(self, x=x0 + np.mod(self.x - x0, period), is_unwrapped=False)

    def walkable_area(self) -> Polygon:
        """The geometry that goes with the stored positions: ``area``; for unwrapped
        periodic rows, ``area`` repeated over every period the tracks visit."""
        if self.area is None:
            raise TrajectoryError(f"{self.source or 'trajectories'}: area: no walkable "
                                  "area given (pass a scenario or world)")
        if not self.is_unwrapped or not len(self):
            return self.area
        x0, period = self.periodic_x
        k_lo = int(math.floor((float(self.x.min()) - x0) / period))
        k_hi = int(math.floor((float(self.x.max()) - x0) / period))
        return self.area.repeated_x(period, k_lo, k_hi)

    def select(self, mask) -> "Trajectories":
        """The rows where ``mask`` is true (frames keep their numbers)."""
        m = np.asarray(mask, bool)
        return replace(self, frame=self.frame[m], id=self.id[m], x=self.x[m], y=self.y[m],
                       orientation=self.orientation[m])


def _ints(a, n: int, name: str, what: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.shape != (n,):
        raise TrajectoryError(f"{what}: {name}: expected shape ({n},), got {arr.shape}")
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
            raise TrajectoryError(f"{what}: {name}: expected integers")
    elif arr.dtype.kind not in "iu" and n:
        raise TrajectoryError(f"{what}: {name}: expected integers, got dtype {arr.dtype}")
    out = arr.astype(np.int64)
    if n and (out.min() < 0 or out.max() > 2 ** 53):
        raise TrajectoryError(f"{what}: {name}: expected integers in 0..2^53, got "
                              f"{int(out.min())}..{int(out.max())}")
    return out


def _floats(a, n: int, name: str, what: str, bound: float) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.shape != (n,):
        raise TrajectoryError(f"{what}: {name}: expected shape ({n},), got {arr.shape}")
    bad = ~np.isfinite(arr) | (np.abs(arr) > bound)
    if bad.any():
        k = int(np.argmax(bad))
        raise TrajectoryError(f"{what}: {name}: expected finite values within "
                              f"+-{bound:g}, got {arr[k]!r} at row {k}")
    return np.ascontiguousarray(arr)


def unwrap_x(frame, ids, x, period: float) -> np.ndarray:
    """Continuous x of tracks wrapped with period ``period`` (module docstring): per id
    in frame order, each step dx becomes dx - period * round(dx / period)."""
    frame = np.asarray(frame)
    ids = np.asarray(ids)
    x = np.asarray(x, dtype=np.float64)
    if not (math.isfinite(period) and period > 0):
        raise TrajectoryError(f"period: expected a number > 0, got {period!r}")
    n = len(x)
    if n < 2:
        return x.copy()
    order = np.lexsort((frame, ids))
    xs = x[order]
    same = ids[order][1:] == ids[order][:-1]
    k = np.where(same, np.round(np.diff(xs) / period), 0.0)
    # cumulative jump count, restarted at the first row of every id
    cum = np.concatenate([[0.0], np.cumsum(k)])
    start = np.concatenate([[True], ~same])
    base = np.maximum.accumulate(np.where(start, np.arange(n), 0))
    shift = cum - cum[base]
    out = np.empty(n)
    out[order] = xs - period * shift
    return out
