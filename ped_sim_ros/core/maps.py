"""Occupancy grids (nav_msgs/OccupancyGrid) and Nav2 map files (map_server YAML + image).

``OccupancyMap``
    A grid in the convention of nav_msgs/OccupancyGrid: ``data[row, col]`` int8 with
    100 occupied, 0 free, -1 unknown; row 0 is the *bottom* row (y = origin y), so
    ``data.ravel()`` is exactly ``OccupancyGrid.data``.
``load_nav2_map`` / ``save_nav2_map``
    Maps are read from and written to the map_server format (a YAML file next to a
    PGM/PNG image), following the rules of ros-navigation/navigation2
    ``nav2_map_server/src/map_io.cpp`` (see ``load_nav2_map``). Rotated maps (origin
    yaw != 0) are refused. A file that cannot be read raises ``MapError``
    (``<file>: <field>: expected ..., got ...``).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .geometry import point_in_polygon
from .space import as_points
from .spec import SpecError, Yaml12Loader, is_number, kind_of, parse_numbers, show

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
    from PIL import Image  # lazy: heavy, and only needed for non-netpbm maps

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


# --------------------------------------------------------------------------- files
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
    yaml_path = Path(yaml_path)
    if not yaml_path.is_file():
        raise MapError(yaml_path, "", "expected an existing Nav2 map YAML file",
                       "no such file")
    try:
        doc = yaml.load(yaml_path.read_text(), Loader=Yaml12Loader)  # noqa: S506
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
