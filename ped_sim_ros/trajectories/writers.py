"""Writers of a ``Trajectories`` table: JuPedSim's SQLite trajectory file and CSV.

JuPedSim SQLite (``.sqlite``), database version 2
-------------------------------------------------
The layout JuPedSim's ``SqliteTrajectoryWriter`` writes (jupedsim 1.4.x,
python_modules/jupedsim/jupedsim/sqlite_serialization.py, ``DATABASE_VERSION = 2``)::

    trajectory_data(frame INTEGER, id INTEGER, pos_x REAL, pos_y REAL,
                    ori_x REAL, ori_y REAL)        index frame_id_idx (frame, id)
    metadata(key TEXT UNIQUE PRIMARY KEY, value TEXT)
        version = 2, fps = frames per second,
        xmin, xmax, ymin, ymax = bounds of the geometry
    geometry(hash INTEGER UNIQUE, wkt TEXT)        the walkable area as WKT
    frame_data(frame INTEGER, geometry_hash INTEGER)   one row per frame

Version 2 because it is what the readers take: PedPy 1.5
(``load_trajectory_from_jupedsim_sqlite`` reads trajectory_data and metadata.fps;
``load_walkable_area_from_jupedsim_sqlite`` accepts versions 1 and 2 only) and
JuPedSim's ``Recording`` (1.4 supports exactly 2; newer JuPedSim upgrades a version 2
file to 3 in place when it opens it, dropping nothing it needs). The orientation is
the unit heading (ori_x, ori_y) = (cos, sin) of ``orientation``. Times are frame /
fps (frame 0 at the table's t0, stored as ``ped_sim_ros.t0``). Extra metadata keys of
ours all start with ``ped_sim_ros.`` (source, t0, periodic_x, positions, notes); the
readers above ask for their own keys only. The geometry hash is the first 8 bytes of
the SHA-256 of the WKT (JuPedSim uses Python's per-process ``hash``; only equality
between geometry.hash and frame_data.geometry_hash matters).

CSV (``.csv``)
--------------
Comment lines starting with ``#``: the format name, ``frame_rate: <frames/s>``,
``t0: <s>``, for a periodic corridor ``periodic_x: <x0> <period>`` and ``positions:
unwrapped|wrapped``, ``walkable_area: <WKT>`` (the world's area; for a periodic
corridor one period [x0, x0 + L), the unwrapped positions lie in its copies shifted by
multiples of L), ``source: <text>``; then one header row and one row per walker and
frame, sorted by frame then id::

    frame,id,time,x,y,orientation
    0,0,0,1.2500000000000000,3.0999999999999999,0.0

``time`` = t0 + frame / frame_rate in s, x and y in m, orientation in rad; floats are
written with 17 significant digits (they read back to the same doubles).
``pandas.read_csv(path, comment="#")`` reads it; ``read_csv`` here reads it back into
a ``Trajectories`` table.

Outputs are written to a temporary file beside the target and renamed into place, so
a failed write leaves no partial file; an existing target is refused unless
``overwrite=True``.
"""
from __future__ import annotations

import hashlib
import os
import sqlite3
import tempfile
from pathlib import Path

import numpy as np

from .table import ExportError, Polygon, Trajectories, TrajectoryError

JUPEDSIM_DB_VERSION = 2
CSV_FORMAT = "ped_sim_ros trajectories csv 1"
CSV_COLUMNS = ("frame", "id", "time", "x", "y", "orientation")
FORMATS = ("jupedsim-sqlite", "csv")


def check_output(path, overwrite: bool = False) -> Path:
    """The output ``path`` as a Path if it can be written: its directory exists and is
    writable, and it does not exist (or ``overwrite``). Else ``ExportError``."""
    p = Path(os.path.expanduser(str(path)))
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise ExportError(f"{path}: is a directory, expected a file name")
    if not parent.is_dir():
        raise ExportError(f"{path}: directory {parent} does not exist")
    if p.exists() and not overwrite:
        raise ExportError(f"{path}: exists (pass overwrite=True, --overwrite, to replace it)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ExportError(f"{path}: directory {parent} is not writable")
    return p


def _publish(tmp: str, target: Path, overwrite: bool) -> None:
    """Move the finished ``tmp`` onto ``target`` (re-checking that it did not appear)."""
    if not overwrite and target.exists():
        os.unlink(tmp)
        raise ExportError(f"{target}: exists (pass overwrite=True, --overwrite, to "
                          "replace it)")
    os.replace(tmp, target)


def _temp_beside(target: Path, suffix: str) -> str:
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix,
                                   dir=str(target.parent if str(target.parent) else "."))
    except OSError as e:
        raise ExportError(f"{target}: cannot write: {e.strerror or e}") from None
    os.close(fd)
    return tmp


def _prepared(traj: Trajectories, unwrap: bool) -> Trajectories:
    if not isinstance(traj, Trajectories):
        raise TrajectoryError(f"trajectories: expected a Trajectories table, got "
                              f"{type(traj).__name__}")
    if not len(traj):
        raise TrajectoryError(f"{traj.source or 'trajectories'}: expected at least one "
                              "row, got an empty table")
    return traj.unwrapped() if unwrap else traj.wrapped()


def _our_metadata(t: Trajectories) -> dict:
    meta = {"ped_sim_ros.source": t.source, "ped_sim_ros.t0": repr(t.t0)}
    if t.periodic_x is not None:
        meta["ped_sim_ros.periodic_x"] = f"x0 {t.periodic_x[0]!r} period {t.periodic_x[1]!r}"
        meta["ped_sim_ros.positions"] = "unwrapped" if t.is_unwrapped else "wrapped"
    for k, v in t.notes.items():
        meta[f"ped_sim_ros.{k}"] = str(v)
    return meta


def geometry_hash(wkt: str) -> int:
    return int.from_bytes(hashlib.sha256(wkt.encode()).digest()[:8], "little", signed=True)


def write_jupedsim_sqlite(traj: Trajectories, path, overwrite: bool = False,
                          unwrap: bool = True) -> Path:
    """Write ``traj`` as a JuPedSim SQLite trajectory file (version 2, module
    docstring). Periodic tables are written unwrapped unless ``unwrap=False``."""
    target = check_output(path, overwrite)
    t = _prepared(traj, unwrap)
    area = t.walkable_area()
    wkt = area.to_wkt()
    ghash = geometry_hash(wkt)
    xmin, ymin, xmax, ymax = area.bounds
    meta = {"version": str(JUPEDSIM_DB_VERSION), "fps": repr(t.frame_rate),
            "xmin": repr(xmin), "xmax": repr(xmax), "ymin": repr(ymin), "ymax": repr(ymax),
            **_our_metadata(t)}
    rows = zip(t.frame.tolist(), t.id.tolist(), t.x.tolist(), t.y.tolist(),
               np.cos(t.orientation).tolist(), np.sin(t.orientation).tolist())
    tmp = _temp_beside(target, ".sqlite")
    try:
        con = sqlite3.connect(tmp)
        try:
            con.execute("PRAGMA journal_mode=OFF")
            con.execute("PRAGMA synchronous=OFF")
            with con:
                con.execute("CREATE TABLE trajectory_data (frame INTEGER NOT NULL, "
                            "id INTEGER NOT NULL, pos_x REAL NOT NULL, pos_y REAL NOT NULL, "
                            "ori_x REAL NOT NULL, ori_y REAL NOT NULL)")
                con.execute("CREATE TABLE metadata (key TEXT NOT NULL UNIQUE PRIMARY KEY, "
                            "value TEXT NOT NULL)")
                con.execute("CREATE TABLE geometry (hash INTEGER NOT NULL, wkt TEXT NOT NULL)")
                con.execute("CREATE UNIQUE INDEX geometry_hash ON geometry (hash)")
                con.execute("CREATE TABLE frame_data (frame INTEGER NOT NULL, "
                            "geometry_hash INTEGER NOT NULL)")
                con.executemany("INSERT INTO metadata VALUES (?, ?)", meta.items())
                con.execute("INSERT INTO geometry VALUES (?, ?)", (ghash, wkt))
                con.executemany("INSERT INTO frame_data VALUES (?, ?)",
                                ((f, ghash) for f in range(t.n_frames)))
                con.executemany("INSERT INTO trajectory_data VALUES (?, ?, ?, ?, ?, ?)", rows)
                con.execute("CREATE INDEX frame_id_idx ON trajectory_data (frame, id)")
        finally:
            con.close()
        _publish(tmp, target, overwrite)
    except sqlite3.Error as e:
        _unlink_quietly(tmp)
        raise ExportError(f"{target}: cannot write the SQLite file: {e}") from None
    except OSError as e:
        _unlink_quietly(tmp)
        if isinstance(e, ExportError):
            raise
        raise ExportError(f"{target}: cannot write: {e.strerror or e}") from None
    return target


def write_csv(traj: Trajectories, path, overwrite: bool = False,
              unwrap: bool = True) -> Path:
    """Write ``traj`` as CSV (module docstring)."""
    target = check_output(path, overwrite)
    t = _prepared(traj, unwrap)
    head = [f"# {CSV_FORMAT}", f"# frame_rate: {t.frame_rate!r}", f"# t0: {t.t0!r}"]
    if t.periodic_x is not None:
        head.append(f"# periodic_x: {t.periodic_x[0]!r} {t.periodic_x[1]!r}")
        head.append(f"# positions: {'unwrapped' if t.is_unwrapped else 'wrapped'}")
    if t.area is not None:
        head.append(f"# walkable_area: {t.area.to_wkt()}")
    if t.source:
        head.append(f"# source: {' '.join(t.source.split())}")
    data = np.column_stack([t.frame, t.id, t.time, t.x, t.y, t.orientation])
    tmp = _temp_beside(target, ".csv")
    try:
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write("\n".join(head) + "\n" + ",".join(CSV_COLUMNS) + "\n")
            np.savetxt(f, data, delimiter=",",
                       fmt=["%d", "%d", "%.17g", "%.17g", "%.17g", "%.17g"])
        _publish(tmp, target, overwrite)
    except OSError as e:
        _unlink_quietly(tmp)
        if isinstance(e, ExportError):
            raise
        raise ExportError(f"{target}: cannot write: {e.strerror or e}") from None
    return target


def read_csv(path) -> Trajectories:
    """A CSV written by ``write_csv`` back as a table (positions as written)."""
    p = Path(path)
    meta, header, skip = {}, None, 0
    try:
        with open(p, encoding="utf-8") as f:
            for line in f:
                skip += 1
                if line.startswith("#"):
                    key, _, value = line[1:].strip().partition(": ")
                    meta[key] = value
                    continue
                header = tuple(line.strip().split(","))
                break
    except OSError as e:
        raise TrajectoryError(f"{path}: cannot read: {e.strerror or e}") from None
    if CSV_FORMAT not in meta:
        raise TrajectoryError(f"{path}: expected a '# {CSV_FORMAT}' first line")
    if header != CSV_COLUMNS:
        raise TrajectoryError(f"{path}: expected the header {','.join(CSV_COLUMNS)}, got "
                              f"{','.join(header or ())!r}")
    data = np.loadtxt(p, delimiter=",", skiprows=skip, ndmin=2, dtype=np.float64)
    if data.shape[1] != len(CSV_COLUMNS):
        raise TrajectoryError(f"{path}: expected {len(CSV_COLUMNS)} columns, got "
                              f"{data.shape[1]}")
    periodic = None
    if "periodic_x" in meta:
        x0, period = (float(v) for v in meta["periodic_x"].split())
        periodic = (x0, period)
    area = None
    if "walkable_area" in meta:
        area = _polygon_from_wkt(meta["walkable_area"], path)
    unwrapped = meta.get("positions") == "unwrapped"
    return Trajectories(frame=data[:, 0], id=data[:, 1], x=data[:, 3], y=data[:, 4],
                        orientation=data[:, 5],
                        frame_rate=float(meta.get("frame_rate", "nan")),
                        t0=float(meta.get("t0", "0")), area=area, periodic_x=periodic,
                        is_unwrapped=unwrapped, source=str(path))


def _polygon_from_wkt(text: str, path) -> Polygon:
    import shapely
    try:
        return Polygon.from_shapely(shapely.from_wkt(text))
    except Exception as e:
        raise TrajectoryError(f"{path}: walkable_area: expected a WKT polygon ({e})") from None


def output_format(path, fmt: str | None = None) -> str:
    """``fmt`` checked, or the format of ``path``'s suffix (.sqlite/.db: jupedsim-sqlite,
    .csv: csv); TrajectoryError otherwise."""
    if fmt is None:
        suffix = Path(str(path)).suffix.lower()
        fmt = {".sqlite": "jupedsim-sqlite", ".db": "jupedsim-sqlite",
               ".csv": "csv"}.get(suffix)
        if fmt is None:
            raise TrajectoryError(f"{path}: expected a .sqlite, .db or .csv file name (or "
                                  f"a format: {', '.join(FORMATS)})")
    if fmt not in FORMATS:
        raise TrajectoryError(f"format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    return fmt


def write(traj: Trajectories, path, fmt: str | None = None, overwrite: bool = False,
          unwrap: bool = True) -> Path:
    """Write in ``fmt`` (jupedsim-sqlite or csv; default from the suffix, see
    ``output_format``)."""
    fmt = output_format(path, fmt)
    if fmt == "jupedsim-sqlite":
        return write_jupedsim_sqlite(traj, path, overwrite, unwrap)
    return write_csv(traj, path, overwrite, unwrap)


def _unlink_quietly(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass
