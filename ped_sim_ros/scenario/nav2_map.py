"""Nav2 map files: the map_server format (a YAML file next to a PGM/PNG image).

``load_nav2_map`` / ``save_nav2_map`` read and write ``core.maps.OccupancyMap`` grids
following the rules of ros-navigation/navigation2 ``nav2_map_server/src/map_io.cpp``
(see ``load_nav2_map``). Rotated maps (origin yaw != 0) are refused. A file that cannot
be read raises ``MapError`` (``<file>: <field>: expected ..., got ...``). A map file is
an input like a scenario: its YAML and image are bounded by ``scenario/limits.py``
(docs/limits.md), which is why the reader lives here and not in core/.
"""
from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np
import yaml

from ped_sim_ros.core.maps import FREE, OCCUPIED, UNKNOWN, MapError, OccupancyMap
from ped_sim_ros.core.spec import SpecError, Yaml12Loader, is_number, kind_of, parse_numbers, show
from ped_sim_ros.scenario import safe_yaml
from ped_sim_ros.scenario.limits import (MAX_FILE_BYTES, MAX_MAP_CELLS, MAX_WORLD_AREA,
                                         MIN_MAP_RESOLUTION, LimitError, at_most,
                                         check_coords, fmt)


# --------------------------------------------------------------------------- sizes first
def image_size(path) -> tuple[int, int]:
    """(width, height) of a map image from its header alone (PGM/PPM: the text header;
    PNG: the IHDR chunk; other formats: Pillow's lazy open, which reads the header)."""
    with open(path, "rb") as f:
        head = f.read(4096)
    if head[:2] in (b"P2", b"P3", b"P5", b"P6"):
        text = re.sub(rb"#[^\n\r]*", b" ", head[2:])
        fields = text.split()
        if len(fields) < 2 or not fields[0].isdigit() or not fields[1].isdigit():
            raise LimitError("", "expected a PGM/PPM header with width and height",
                             repr(head[:20]))
        return int(fields[0]), int(fields[1])
    if head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR":
        return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    import warnings

    from PIL import Image
    Image.MAX_IMAGE_PIXELS = None  # we bound the size ourselves, below
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with Image.open(path) as im:
            return im.size


def check_map_file(yaml_path, field: str = "world.map") -> tuple[int, int, float]:
    """Before a Nav2 map is decoded: its YAML (size, nesting, aliases) and its image's
    cell count from the header, and the extent it gives the world. Returns (width,
    height, resolution) when it could read them; malformed maps are left to the map
    loader's own messages."""
    yaml_path = Path(yaml_path)
    size = yaml_path.stat().st_size
    at_most(field, size, MAX_FILE_BYTES, "bytes of map YAML", "")
    try:
        doc = safe_yaml.load(yaml_path.read_text(encoding="utf-8"))
    except safe_yaml.YamlLimitError as e:
        raise LimitError(field, f"map file {yaml_path}: line {e.line}: "
                         + e.message.split(", got ")[0], e.message.split(", got ")[-1]) from None
    except Exception:  # unreadable or invalid YAML: the map loader says what is wrong
        return None
    if not isinstance(doc, dict) or not isinstance(doc.get("image"), str):
        return None
    img = Path(doc["image"])
    img = img if img.is_absolute() else yaml_path.parent / img
    if not img.is_file():
        return None
    try:
        w, h = image_size(img)
    except Exception:  # not an image we can size: the loader refuses it with its reason
        return None
    if w * h > MAX_MAP_CELLS:
        raise LimitError(field, f"expected a map image of at most {fmt(MAX_MAP_CELLS)} cells "
                         f"(the ROS node's SetMap limit)", f"{w} x {h} = {w * h:.3g} cells "
                         f"in {img.name} (from its header)")
    res = doc.get("resolution")
    if isinstance(res, (int, float)) and not isinstance(res, bool) and math.isfinite(res):
        if res <= 0:
            return None  # the map loader's message: "expected a number > 0"
        if res < MIN_MAP_RESOLUTION:
            raise LimitError(field, f"expected a map resolution >= {MIN_MAP_RESOLUTION} m",
                             f"{res!r} in {yaml_path.name}")
        area = w * h * float(res) ** 2
        if area > MAX_WORLD_AREA:
            raise LimitError(field, f"expected a map extent of at most {fmt(MAX_WORLD_AREA)} "
                             f"m^2 (the ROS node's world limit)", f"{w} x {h} cells at "
                             f"{res!r} m = {area:.3g} m^2")
        origin = doc.get("origin")
        if isinstance(origin, list) and len(origin) >= 2:
            try:
                check_coords(f"{field} origin", [origin[0], origin[1],
                                                 origin[0] + w * res, origin[1] + h * res])
            except (TypeError, ValueError) as e:
                if isinstance(e, LimitError):
                    raise
        return w, h, float(res)
    return w, h, math.nan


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
    Bounds (docs/limits.md): the YAML is at most ``MAX_FILE_BYTES`` and read with the
    budgets of ``scenario.safe_yaml`` (nesting, nodes, alias expansion); the image has
    at most ``MAX_MAP_CELLS`` cells, read from its header before it is decoded.
    Images: PGM (P5 binary and P2 ASCII, 8/16-bit) with our own reader; PNG and other
    formats through Pillow (matplotlib's image dependency).
    """
    yaml_path = Path(yaml_path)
    if not yaml_path.is_file():
        raise MapError(yaml_path, "", "expected an existing Nav2 map YAML file",
                       "no such file")
    size = yaml_path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise MapError(yaml_path, "", f"expected a map YAML of at most "
                       f"{MAX_FILE_BYTES} bytes", f"{size} bytes")
    try:
        doc = safe_yaml.load(yaml_path.read_text(), base=Yaml12Loader)
    except safe_yaml.YamlLimitError as e:
        expected, _, got = e.message.partition(", got ")
        raise MapError(yaml_path, f"line {e.line}", expected, got or "more") from None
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
    try:   # the cells from the header, before anything is decoded
        w, h = image_size(img_path)
    except Exception:  # noqa: BLE001 - not an image we can size: the decoder says why
        w = h = 0
    if w * h > MAX_MAP_CELLS:
        raise MapError(yaml_path, "image", f"expected a map image of at most "
                       f"{fmt(MAX_MAP_CELLS)} cells", f"{w} x {h} = "
                       f"{w * h:.3g} cells in {img_path.name} (from its header)")
    try:
        gray, alpha = read_map_image(img_path)
    except Exception as e:  # any decoder failure is a malformed map
        raise MapError(yaml_path, "image", f"expected a readable map image ({img_path.name})",
                       str(e).splitlines()[0] if str(e) else type(e).__name__) from None
    cells = image_to_occupancy(gray, alpha, mode, negate, occupied_thresh, free_thresh)
    return OccupancyMap(np.flipud(cells).copy(), resolution, tuple(origin),
                        source=str(yaml_path), image=str(img_path))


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
