"""Fundamental diagram and bottleneck flow measured with PedPy, from a ``Trajectories``
table (the optional extra ``analysis``: ``pip install -e .[analysis]``).

PedPy (PedestrianDynamics/pedpy, the Jülich analysis library used with JuPedSim) is the
community's reference implementation of the measurement methods of Zhang et al. 2011
("Transitions in pedestrian fundamental diagrams of straight corridors and
T-junctions", J. Stat. Mech. P06004) and of the N-t / flow analysis of Seyfried et al.
2009 (bottlenecks). What is used here, each PedPy function by name:

Fundamental diagram in a measurement area M (``fundamental_diagram``)
    classic density  rho_c(t) = N_M(t) / |M|            ``compute_classic_density``
    Voronoi density  rho_V(t) = sum_i |V_i cap M| / |V_i| / |M|
                                  ``compute_individual_voronoi_polygons`` +
                                  ``compute_voronoi_density``
    mean speed       v(t) = <v_i(t)> over walkers in M   ``compute_mean_speed_per_frame``
    Voronoi speed    v_V(t) = sum_i v_i |V_i cap M| / |M|   ``compute_voronoi_speed``
    with v_i(t) = (X(t + n) - X(t - n)) . d / (2 n / fps)  ``compute_individual_speed``
    (projected on the movement direction d, one-sided at the ends of a track).
    Means over the frames with t_from <= t <= t_to.

Bottleneck at a measurement line L (``bottleneck_flow``)
    N-t curve and crossing frames (first crossing of each walker: the frame whose step
    from the previous frame crosses L)     ``compute_n_t``
    steady flow J = (k_hi - k_lo) / (t_(k_hi) - t_(k_lo)) over the crossing times,
    k = round(lo n), round(hi n) (core.metrics.steady_flow on PedPy's crossings: PedPy
    has no estimator that selects a phase by passing number)
    PedPy's flow over the same phase: ``compute_flow`` on the N-t curve of the walkers
    who passed k_lo-th to k_hi-th, in windows of ``window`` s (each window ends at the
    last crossing in it, the next starts there: J_w = N_w / Delta t_w), and their mean.
    It is the same kind of estimator on the same passings, but PedPy drops the last,
    incomplete window, which in a draining room holds the slowest part of the phase,
    so its mean lies a little above J (test_pedpy_metrics.py states by how much).
    PedPy (1.5) counts a crossing only when the track has a frame after it (the
    movement window at a track's last frame is empty), so record at least two frames
    after the last passing and frames dense enough that every walker is seen past the
    line before it is removed. It misses a walker whose step ends less than 1e-5 m past
    the line (``missed_crossings`` counts them; about one crossing in 10^4 with steps
    of 0.1 m).
    Frame quantisation: with frames every k steps, each PedPy crossing time is the first
    frame at or after the step that crossed, later by 0 .. delta = (k - 1) dt, so J
    moves by at most delta / (T - delta) relatively, T = t_(k_hi) - t_(k_lo); with a
    frame every step (what studies.bottleneck records) the crossing times are those
    of the steps.

Periodic corridors: speeds and crossings come from the unwrapped tracks (table.py);
densities from the positions wrapped into the corridor, with the Voronoi cells computed
on the walkers plus their images shifted by +-L (ids offset), so that cells near the
seams are those of the periodic crowd; only the walkers' own cells are kept.

What this replaced (issue 16): studies.fundamental measured a classic density and an
arithmetic mean of the walkers' velocities in a strip, studies.bottleneck detected the
passings at a line itself; both now measure with the functions here
(``fundamental_diagram``, ``bottleneck_flow``). What PedPy has no equivalent of stays
in core/metrics.py (its docstring lists it).
"""
from __future__ import annotations

import math

import numpy as np

from .table import Trajectories, TrajectoryError


#: The one line printed when PedPy is missing (ped-sim experiment, the studies).
MISSING = ("needs PedPy, the optional extra 'analysis': pip install -e '.[analysis]' "
           "(./dev installs it)")


def pedpy_missing() -> str | None:
    """None if PedPy can be imported, else the one-line reason (``MISSING``)."""
    try:
        import pedpy  # noqa: F401
    except ImportError:
        return MISSING
    return None


def _pedpy():
    try:
        import pedpy
    except ImportError:
        raise TrajectoryError(f"PedPy metrics: {MISSING}") from None
    return pedpy


def pedpy_version() -> str:
    """"PedPy X.Y.Z" (TrajectoryError with the ``MISSING`` line without it)."""
    return f"PedPy {_pedpy().__version__}"


def _frame_df(traj: Trajectories, x=None, ids=None, frame=None, y=None):
    import pandas as pd
    return pd.DataFrame({"id": traj.id if ids is None else ids,
                         "frame": traj.frame if frame is None else frame,
                         "x": traj.x if x is None else x,
                         "y": traj.y if y is None else y})


def to_pedpy(traj: Trajectories, unwrap: bool = True):
    """(pedpy.TrajectoryData, pedpy.WalkableArea) of the table (unwrapped tracks in a
    periodic corridor unless ``unwrap=False``)."""
    pedpy = _pedpy()
    t = traj.unwrapped() if unwrap else traj.wrapped()
    data = pedpy.TrajectoryData(data=_frame_df(t), frame_rate=t.frame_rate)
    area = pedpy.WalkableArea(t.walkable_area().to_shapely()) if t.area is not None else None
    return data, area


def _measurement_area(pedpy, area):
    a = np.asarray(area, float)
    if a.shape == (4,):
        x0, y0, x1, y1 = a
        if not (x0 < x1 and y0 < y1):
            raise TrajectoryError(f"measurement area: expected x0 < x1 and y0 < y1, got "
                                  f"{tuple(a)}")
        a = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    if a.ndim != 2 or a.shape[1] != 2 or len(a) < 3 or not np.all(np.isfinite(a)):
        raise TrajectoryError(f"measurement area: expected [x0, y0, x1, y1] or >= 3 "
                              f"vertices, got {np.asarray(area).tolist()!r}")
    return pedpy.MeasurementArea(a.tolist())


def _window(traj: Trajectories, t_from, t_to) -> np.ndarray:
    t = traj.time
    lo = -math.inf if t_from is None else float(t_from) - 1e-9
    hi = math.inf if t_to is None else float(t_to) + 1e-9
    return (t >= lo) & (t <= hi)


def _stats(series) -> dict:
    a = np.asarray(series, float)
    a = a[np.isfinite(a)]
    if not len(a):
        return {"mean": None, "sd": None, "n": 0}
    return {"mean": float(a.mean()), "sd": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
            "n": int(len(a))}


def individual_speeds(traj: Trajectories, frame_step: int, direction=None):
    """PedPy's ``compute_individual_speed`` on the (unwrapped) tracks, one-sided at the
    ends of every track so that every row has a speed. DataFrame id, frame, speed."""
    pedpy = _pedpy()
    data, _ = to_pedpy(traj, unwrap=True)
    return pedpy.compute_individual_speed(
        traj_data=data, frame_step=int(frame_step),
        movement_direction=None if direction is None else np.asarray(direction, float),
        speed_calculation=pedpy.SpeedCalculation.BORDER_SINGLE_SIDED)


def periodic_voronoi_cells(t: Trajectories, margin: float = 5.0):
    """PedPy's individual Voronoi cells (id, frame, polygon, density) of a periodic
    table: the wrapped walkers plus their images at +-L within ``margin`` m of the
    seams, in the corridor grown by ``margin``; only the walkers' own cells returned
    (they tile one period)."""
    pedpy = _pedpy()
    import shapely
    if t.area is None or t.periodic_x is None:
        raise TrajectoryError("periodic Voronoi cells: expected a periodic table with its "
                              "walkable area")
    x0, period = t.periodic_x
    if not (0 < margin < period / 2):
        raise TrajectoryError(f"periodic Voronoi cells: margin: expected 0 < margin < "
                              f"period / 2 = {period / 2:g} m, got {margin!r}")
    w = t.wrapped()
    near_lo = w.x < x0 + margin
    near_hi = w.x > x0 + period - margin
    big = int(w.id.max()) + 1
    ids = np.concatenate([w.id, w.id[near_lo] + big, w.id[near_hi] + 2 * big])
    xs = np.concatenate([w.x, w.x[near_lo] + period, w.x[near_hi] - period])
    ys = np.concatenate([w.y, w.y[near_lo], w.y[near_hi]])
    fr = np.concatenate([w.frame, w.frame[near_lo], w.frame[near_hi]])
    _, y0_, _, y1_ = t.area.bounds
    grown = t.area.repeated_x(period, -1, 1).to_shapely()
    grown = shapely.intersection(grown, shapely.box(x0 - margin, y0_ - 1, x0 + period +
                                                    margin, y1_ + 1))
    data = pedpy.TrajectoryData(data=_frame_df(t, x=xs, ids=ids, frame=fr, y=ys),
                                frame_rate=t.frame_rate)
    cells = pedpy.compute_individual_voronoi_polygons(
        traj_data=data, walkable_area=pedpy.WalkableArea(grown))
    return cells[cells.id < big]


def fundamental_diagram(traj: Trajectories, area, t_from: float | None = None,
                        t_to: float | None = None, frame_step: int = 1, direction=(1.0, 0.0),
                        voronoi: bool = True, periodic_margin: float = 5.0) -> dict:
    """Classic and Voronoi density and mean and Voronoi speed in the measurement
    ``area`` ([x0, y0, x1, y1] or vertices, simulator coordinates) over the frames with
    t_from <= t <= t_to (module docstring). Speeds are projected on ``direction``
    (None: the speed |dX| / dt) over +-``frame_step`` frames. Returns
    ``{"density_classic", "density_voronoi", "speed_mean", "speed_voronoi"}`` each as
    {"mean", "sd", "n"} over frames, plus "frames" and the per-frame "series"."""
    pedpy = _pedpy()
    if traj.area is None and voronoi:
        raise TrajectoryError(f"{traj.source or 'trajectories'}: area: the Voronoi density "
                              "needs the walkable area")
    if isinstance(frame_step, bool) or not isinstance(frame_step, (int, np.integer)) or \
            not 1 <= frame_step <= 10_000:
        raise TrajectoryError(f"frame_step: expected an integer in 1..10000, got {frame_step!r}")
    ma = _measurement_area(pedpy, area)
    speeds = individual_speeds(traj, frame_step, direction)
    w = traj.wrapped()
    sel = _window(w, t_from, t_to)
    if not sel.any():
        raise TrajectoryError(f"{traj.source or 'trajectories'}: no frames between "
                              f"t_from={t_from} and t_to={t_to}")
    wsel = w.select(sel)
    data = pedpy.TrajectoryData(data=_frame_df(wsel), frame_rate=w.frame_rate)
    frames = np.unique(wsel.frame)
    rho = pedpy.compute_classic_density(traj_data=data, measurement_area=ma)
    rho = rho[rho.frame.isin(frames)]
    key = speeds.frame.isin(frames)
    v = pedpy.compute_mean_speed_per_frame(traj_data=data, individual_speed=speeds[key],
                                           measurement_area=ma)
    v = v[v.frame.isin(frames)]
    # frames without anyone in M have no mean speed (PedPy fills 0): left out
    occupied = rho.set_index("frame").density.reindex(v.frame).to_numpy() > 0
    out = {"frames": int(len(frames)), "frame_rate": traj.frame_rate,
           "frame_step": int(frame_step), "area": ma.polygon.wkt,
           "density_classic": _stats(rho.density), "speed_mean": _stats(v.speed[occupied]),
           "series": {"time": (traj.t0 + frames / traj.frame_rate).tolist(),
                      "density_classic": rho.density.tolist(),
                      "speed_mean": v.speed.tolist()}}
    if voronoi:
        if traj.periodic_x is not None:
            cells = periodic_voronoi_cells(wsel, periodic_margin)
        else:
            cells = pedpy.compute_individual_voronoi_polygons(
                traj_data=data, walkable_area=pedpy.WalkableArea(traj.area.to_shapely()))
        rho_v, inter = pedpy.compute_voronoi_density(individual_voronoi_data=cells,
                                                     measurement_area=ma)
        rho_v = rho_v[rho_v.frame.isin(frames)]
        inter = inter.dropna(subset=["intersection"])
        inter = inter.merge(speeds[["id", "frame"]], on=["id", "frame"])
        v_v = pedpy.compute_voronoi_speed(traj_data=data, individual_speed=speeds[key],
                                          individual_voronoi_intersection=inter,
                                          measurement_area=ma)
        v_v = v_v[v_v.frame.isin(frames)]
        out["density_voronoi"] = _stats(rho_v.density)
        out["speed_voronoi"] = _stats(v_v.speed)
        out["series"]["density_voronoi"] = rho_v.density.tolist()
        out["series"]["speed_voronoi"] = v_v.speed.tolist()
    return out


def missed_crossings(traj: Trajectories, line, counted_ids) -> int:
    """Walkers with a step between two successive frames that touches ``line`` (a
    shapely LineString) but no crossing in ``counted_ids``: a check of PedPy's
    ``compute_n_t``, which (1.5.1, method_utils._compute_crossing_frames) does not count
    a step that ends less than 1e-5 m from the line and, when that end lies just past
    the line, not the next step either (it starts beyond the line, not on it): such a
    walker is never counted; nor one whose crossing is the track's last step (no frame
    after it). Not a measurement; reported beside PedPy's."""
    import shapely
    t = traj.unwrapped()
    order = np.lexsort((t.frame, t.id))
    ids, xy = t.id[order], np.column_stack([t.x[order], t.y[order]])
    same = ids[1:] == ids[:-1]
    if not same.any():
        return 0
    steps = shapely.linestrings(np.stack([xy[:-1][same], xy[1:][same]], axis=1))
    touching = np.unique(ids[1:][same][shapely.intersects(steps, line)])
    return int(np.count_nonzero(~np.isin(touching, np.asarray(counted_ids))))


def bottleneck_flow(traj: Trajectories, line, n: int | None = None, lo: float = 0.1,
                    hi: float = 0.8, window: float = 5.0, frame_step: int = 1) -> dict:
    """Flow through the measurement ``line`` [[x0, y0], [x1, y1]] (module docstring):
    PedPy's N-t curve and crossing times, the steady flow ``flow`` between the lo- and
    hi-fraction passings of ``n`` walkers (default: every id in the table; NaN if fewer
    passed), and PedPy's ``compute_flow`` over the same passings in windows of
    ``window`` s: ``phase_windows`` (1/s), ``phase_windows_speed`` (m/s, at the line)
    and their mean ``flow_pedpy`` (NaN without a complete window); ``missed_crossings``
    counts the walkers PedPy's N-t leaves out (``missed_crossings``)."""
    pedpy = _pedpy()
    from ped_sim_ros.core.metrics import steady_flow
    ln = np.asarray(line, float)
    if ln.shape != (2, 2) or not np.all(np.isfinite(ln)) or np.array_equal(ln[0], ln[1]):
        raise TrajectoryError(f"measurement line: expected two distinct points "
                              f"[[x0, y0], [x1, y1]], got {np.asarray(line).tolist()!r}")
    if not (isinstance(window, (int, float)) and math.isfinite(window) and
            1.0 / traj.frame_rate <= window <= 3600.0):
        raise TrajectoryError(f"window: expected a number of seconds in [one frame = "
                              f"{1.0 / traj.frame_rate:g}, 3600], got {window!r}")
    ml = pedpy.MeasurementLine(ln.tolist())
    n = int(len(traj.ids)) if n is None else int(n)
    data, _ = to_pedpy(traj, unwrap=True)
    nt, crossing = pedpy.compute_n_t(traj_data=data, measurement_line=ml)
    crossing = crossing.sort_values(["frame", "id"], kind="stable")
    times = traj.t0 + crossing.frame.to_numpy() / traj.frame_rate
    steps = nt.cumulative_pedestrians.diff().fillna(nt.cumulative_pedestrians).to_numpy() != 0
    out = {"n": n, "passed": int(len(times)), "times": times.tolist(),
           "flow": steady_flow(times, n, lo, hi), "frame_rate": traj.frame_rate,
           "n_t": {"time": (traj.t0 + nt.frame[steps] / traj.frame_rate).tolist(),
                   "count": nt.cumulative_pedestrians[steps].tolist()},
           "window": float(window), "phase_windows": [], "phase_windows_speed": [],
           "flow_pedpy": math.nan,
           "missed_crossings": missed_crossings(traj, ml.line, crossing.id.to_numpy())}
    k_lo, k_hi = int(round(lo * n)), int(round(hi * n))
    if len(times) <= k_hi or k_hi <= k_lo:
        return out
    phase = crossing.id.to_numpy()[k_lo:k_hi + 1]
    sub = traj.select(np.isin(traj.id, phase))
    sdata, _ = to_pedpy(sub, unwrap=True)
    snt, scross = pedpy.compute_n_t(traj_data=sdata, measurement_line=ml)
    speeds = individual_speeds(sub, frame_step)
    fl = pedpy.compute_flow(nt=snt, crossing_frames=scross, individual_speed=speeds,
                            delta_frame=max(1, int(round(window * traj.frame_rate))),
                            frame_rate=traj.frame_rate)
    if len(fl):
        out["phase_windows"] = fl.flow.tolist()
        out["phase_windows_speed"] = fl.mean_speed.tolist()
        out["flow_pedpy"] = float(fl.flow.mean())
    return out
