"""Trajectory export (issue 16), without ROS: the table, unwrapping of periodic
corridors, the walkable area, the JuPedSim SQLite and CSV writers, the headless source.
The SQLite files are read back with PedPy (and JuPedSim's Recording where installed)."""
from __future__ import annotations

import math
import os
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from ped_sim_ros.core.geometry import polygon_area
from ped_sim_ros.core.params import SocialForceParams
from ped_sim_ros.core.scenario_run import ScenarioRun
from ped_sim_ros.core.sim import Simulation
from ped_sim_ros.scenario import load_scenario, scenario_from_dict
from ped_sim_ros.trajectories import (ExportError, FrameRecorder, Polygon, Trajectories,
                                      TrajectoryError, read_csv, unwrap_x, write_csv,
                                      write_jupedsim_sqlite)
from ped_sim_ros.trajectories import commands, geometry, writers


def small_table(**kw) -> Trajectories:
    args = dict(frame=[0, 0, 1, 1], id=[3, 5, 3, 5], x=[1.0, 2.0, 1.1, 2.1],
                y=[1.0, 1.0, 1.0, 1.0], orientation=[0.0, 0.0, 0.1, 3.0], frame_rate=10.0,
                area=Polygon.rect(0, 0, 5, 2))
    args.update(kw)
    return Trajectories(**args)


def periodic_run(steps: int = 800, every: int = 5, seed: int = 3):
    """A 16 m periodic corridor, 20 walkers each way: most cross the seam in 40 s."""
    p = SocialForceParams()
    sim = Simulation((0, 0, 16, 4), walls=[[[0, 0], [16, 0]], [[0, 4], [16, 4]]],
                     periodic_x=True, params=p, seed=seed, parallel=False)
    east = sim.add_route([sim.add_destination(direction=(1, 0))])
    west = sim.add_route([sim.add_destination(direction=(-1, 0))])
    rng = np.random.default_rng(seed)
    for r in (east, west):
        sim.add_walkers(np.column_stack([rng.uniform(0, 16, 20), rng.uniform(0.5, 3.5, 20)]),
                        r)
    rec = FrameRecorder(sim, every=every)
    sim.step(steps)
    return sim, rec.trajectories()


# --------------------------------------------------------------------------- table
def test_unwrap_recovers_continuous_tracks():
    # tracks that start inside one period and move less than L/2 a frame: wrapping them
    # and unwrapping gives them back (up to the rounding of x mod L)
    rng = np.random.default_rng(0)
    L = 7.0
    frames, ids, xs = [], [], []
    for i in range(30):
        f = np.sort(rng.choice(200, 120, replace=False))        # gaps between frames
        steps = rng.uniform(-0.4, 0.4, len(f)) * np.diff(np.r_[0, f]).clip(max=8)
        x = rng.uniform(0, L) + np.cumsum(steps) - steps[0]
        frames.append(f)
        ids.append(np.full(len(f), i))
        xs.append(x)
    frame, ident, x = (np.concatenate(a) for a in (frames, ids, xs))
    assert np.abs(np.diff(x)[np.diff(ident) == 0]).max() < L / 2
    assert (np.ptp(x) > 3 * L)                                  # far beyond one period
    wrapped = np.mod(x, L)
    order = np.random.default_rng(1).permutation(len(x))        # row order must not matter
    got = unwrap_x(frame[order], ident[order], wrapped[order], L)
    np.testing.assert_allclose(got, x[order], atol=1e-9)


def test_periodic_headless_run_unwraps_to_continuous_tracks():
    sim, traj = periodic_run()
    L = 16.0
    order = np.lexsort((traj.frame, traj.id))
    raw_dx = np.diff(traj.x[order])[np.diff(traj.id[order]) == 0]
    # not vacuous: wrapped tracks do jump at the seam
    assert np.abs(raw_dx).max() > L / 2
    u = traj.unwrapped()
    assert u.is_unwrapped and u.periodic_x == (0.0, L)
    o2 = np.lexsort((u.frame, u.id))
    dx = np.diff(u.x[o2])[np.diff(u.id[o2]) == 0]
    dframe = np.diff(u.frame[o2])[np.diff(u.id[o2]) == 0]
    # physical bound on a frame's move: the speed cap max_speed_factor * speed_max
    p = sim.params
    vmax = p.max_speed_factor * p.speed_max
    assert np.all(np.abs(dx) <= vmax * dframe / traj.frame_rate + 1e-9)
    # walkers went round more than once (unwrapped span > L), and wrapping back is exact
    assert np.ptp(u.x) > 2 * L
    np.testing.assert_allclose(u.wrapped().x, traj.x, atol=1e-9)
    # the geometry written with unwrapped rows covers every unwrapped position
    area = u.walkable_area().to_shapely()
    import shapely
    assert shapely.covers(area, shapely.points(np.column_stack([u.x, u.y]))).all()
    assert area.area == pytest.approx(4.0 * L * round(area.area / (4.0 * L)))


def test_trajectories_modules_import_no_cycle():
    # every import between the modules of ped_sim_ros/trajectories, at the top of a
    # file or inside a function, forms an acyclic graph (table.py, the base, imports
    # none of its siblings)
    import ast
    import ped_sim_ros.trajectories as pkg
    root = Path(pkg.__file__).parent
    names = {f.stem for f in root.glob("*.py")} - {"__init__"}
    edges = {}
    for n in names:
        tree = ast.parse((root / f"{n}.py").read_text(encoding="utf-8"))
        deps = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                mod = node.module or ""
                if node.level == 1:
                    deps |= {mod} if mod else {a.name for a in node.names}
                elif mod.startswith("ped_sim_ros.trajectories."):
                    deps.add(mod.split(".")[2])
                elif mod == "ped_sim_ros.trajectories":
                    deps |= {a.name for a in node.names}
        edges[n] = deps & names
    assert edges["table"] == set()
    state = {}

    def visit(n, path):
        assert state.get(n) != "open", f"import cycle: {' -> '.join(path + [n])}"
        if state.get(n) == "done":
            return
        state[n] = "open"
        for m in sorted(edges[n]):
            visit(m, path + [n])
        state[n] = "done"
    for n in sorted(names):
        visit(n, [])


@pytest.mark.parametrize("field,value,text", [
    ("x", [1.0, math.nan, 1.0, 1.0], "x: expected finite values"),
    ("frame_rate", 0.0, "frame_rate: expected a number in (0, 1000]"),
    ("frame", [0, 0, 1, -1], "frame: expected integers in 0..2^53"),
    ("id", [3, 3, 3, 5], "expected one row per (frame, id), got frame 0 id 3 twice"),
    ("y", [1.0, 1.0, 1e9, 1.0], "y: expected finite values within +-1e+07"),
])
def test_bad_table_input_is_one_clear_line(field, value, text):
    with pytest.raises(TrajectoryError) as e:
        small_table(**{field: value})
    assert text in str(e.value) and "\n" not in str(e.value)


def test_rows_are_sorted_and_orientation_kept():
    t = small_table(frame=[1, 0, 1, 0], id=[5, 5, 3, 3], x=[4.0, 3.0, 2.0, 1.0])
    assert t.frame.tolist() == [0, 0, 1, 1] and t.id.tolist() == [3, 5, 3, 5]
    assert t.x.tolist() == [1.0, 3.0, 2.0, 4.0]
    assert small_table(orientation=[0.0, 0.0, 0.1, 3.0]).orientation[3] == 3.0
    assert small_table(orientation=[0, 0, 0, 3 * math.pi / 2]).orientation[3] == \
        pytest.approx(-math.pi / 2)


# --------------------------------------------------------------------------- geometry
def test_walkable_area_has_the_pillar_as_hole():
    sc = load_scenario("default")
    area = geometry.area_of_world(sc.world, [[5.0, 3.0]])
    assert len(area.holes) == 1
    pillar = polygon_area(sc.world.obstacles[0])
    assert area.area == pytest.approx(30 * 6 - pillar, rel=1e-12)


def room_world(walkers_in_both: bool, gap: float = 0.0):
    """Two 4 x 4 rooms side by side, closed walls between them (``gap`` m apart); a
    pillar in the left one."""
    data = {"name": "rooms", "world": {
        "bounds": [0, 0, 8, 4], "walls": [[[4, 0], [4, 4]], [[4 + gap, 0], [4 + gap, 4]]],
        "obstacles": [[[1, 1], [2, 1], [2, 2], [1, 2]]]},
        "flows": [{"source": {"rect": [0.2, 0.2, 0.8, 3.8]}, "goals": [{"point": [3, 3]}],
                   "initial": 1}]}
    sc = scenario_from_dict(data, source="<rooms>")
    pts = [[0.5, 0.5], [6.0, 2.0]] if walkers_in_both else [[0.5, 0.5], [3.0, 3.5]]
    return sc.world, pts


def test_walkable_area_keeps_the_visited_room_only():
    world, pts = room_world(False)
    area = geometry.area_of_world(world, pts)
    assert area.bounds == (0.0, 0.0, 4.0, 4.0)              # the right room dropped
    assert area.area == pytest.approx(16 - 1)               # minus the pillar


def test_walkable_area_joins_rooms_sharing_a_wall_with_a_warning():
    world, pts = room_world(True)
    with pytest.warns(geometry.GeometryWarning, match="walkers in 2 regions"):
        area = geometry.area_of_world(world, pts)
    assert area.area == pytest.approx(32 - 1)


def test_walkable_area_of_separated_rooms_is_one_clear_error():
    world, pts = room_world(True, gap=0.5)      # an unvisited strip between them
    with pytest.raises(TrajectoryError, match="expected one connected region, got 2"):
        geometry.area_of_world(world, pts)


def test_walkable_area_of_a_map_world():
    sc = load_scenario("map_room")
    run = ScenarioRun(sc, parallel=False)
    rec = FrameRecorder(run, every=10)
    run.advance(2.0)
    t = rec.trajectories(world=sc.world)
    import shapely
    area = t.area.to_shapely()
    # every recorded position is walkable, and the blocked cells are cut out
    assert shapely.covers(area, shapely.points(np.column_stack([t.x, t.y]))).all()
    m = sc.world.map
    blocked = m.occupied_mask()
    rows, cols = np.nonzero(blocked)
    centres = np.column_stack([m.origin[0] + (cols + 0.5) * m.resolution,
                               m.origin[1] + (rows + 0.5) * m.resolution])
    assert not shapely.contains_xy(area, centres[:, 0], centres[:, 1]).any()


# --------------------------------------------------------------------------- writers
@pytest.fixture(scope="module")
def default_run():
    sc = load_scenario("default")
    run = ScenarioRun(sc, parallel=False)
    rec = FrameRecorder(run, every=4)
    run.advance(15.0)
    return sc, run, rec.trajectories(world=sc.world)


def test_headless_frames(default_run):
    sc, run, t = default_run
    dt = sc.social_force.dt
    assert t.frame_rate == pytest.approx(1 / (4 * dt))
    assert t.n_frames == int(round(15.0 / dt)) // 4 + 1
    # the last frame is the final state, row for row
    last = t.select(t.frame == t.frame.max())
    st = run.sim.state
    order = np.argsort(st.id)
    assert last.id.tolist() == st.id[order].tolist()
    np.testing.assert_array_equal(last.x, st.pos[order, 0])
    vel = st.vel[order]
    moving = np.hypot(vel[:, 0], vel[:, 1]) > 0.01
    np.testing.assert_allclose(last.orientation[moving],
                               np.arctan2(vel[moving, 1], vel[moving, 0]), atol=1e-12)


def test_sqlite_round_trip_through_pedpy(default_run, tmp_path):
    pedpy = pytest.importorskip("pedpy")
    _, _, t = default_run
    out = write_jupedsim_sqlite(t, tmp_path / "run.sqlite")
    data = pedpy.load_trajectory_from_jupedsim_sqlite(trajectory_file=out)
    area = pedpy.load_walkable_area_from_jupedsim_sqlite(trajectory_file=out)
    assert data.frame_rate == t.frame_rate
    assert data.data.frame.nunique() == len(np.unique(t.frame))
    assert data.data.id.nunique() == len(t.ids)
    df = data.data.sort_values(["frame", "id"])
    np.testing.assert_array_equal(df.frame.to_numpy(), t.frame)
    np.testing.assert_array_equal(df.id.to_numpy(), t.id)
    np.testing.assert_array_equal(df.x.to_numpy(), t.x)        # REAL = the same doubles
    np.testing.assert_array_equal(df.y.to_numpy(), t.y)
    assert area.area == pytest.approx(t.area.area, rel=1e-12)
    assert len(area.polygon.interiors) == 1
    assert pedpy.is_trajectory_valid(traj_data=data, walkable_area=area)
    with sqlite3.connect(out) as con:
        meta = dict(con.execute("SELECT key, value FROM metadata"))
        n_frame_rows = con.execute("SELECT count(*) FROM frame_data").fetchone()[0]
        ori = np.array(con.execute("SELECT ori_x, ori_y FROM trajectory_data "
                                   "ORDER BY frame, id").fetchall())
    assert meta["version"] == "2" and float(meta["fps"]) == t.frame_rate
    assert n_frame_rows == t.n_frames
    np.testing.assert_allclose(np.arctan2(ori[:, 1], ori[:, 0]), t.orientation, atol=1e-12)


def test_sqlite_opens_in_jupedsim_recording(default_run, tmp_path):
    jps = pytest.importorskip("jupedsim")
    _, _, t = default_run
    out = write_jupedsim_sqlite(t, tmp_path / "run.sqlite")
    rec = jps.Recording(str(out))
    assert rec.num_frames == t.n_frames and rec.fps == t.frame_rate
    f = t.n_frames // 2
    frame = rec.frame(f)
    rows = t.select(t.frame == f)
    assert [a.id for a in frame.agents] == rows.id.tolist()
    np.testing.assert_array_equal([a.position[0] for a in frame.agents], rows.x)
    assert rec.geometry().area == pytest.approx(t.area.area)


def test_csv_round_trip(default_run, tmp_path):
    _, _, t = default_run
    out = write_csv(t, tmp_path / "run.csv")
    back = read_csv(out)
    for name in ("frame", "id", "x", "y", "orientation"):
        np.testing.assert_array_equal(getattr(back, name), getattr(t, name))
    assert back.frame_rate == t.frame_rate and back.t0 == t.t0
    np.testing.assert_array_equal(back.area.shell, t.area.shell)
    text = out.read_text().splitlines()
    assert text[0] == f"# {writers.CSV_FORMAT}"
    header = next(line for line in text if not line.startswith("#"))
    assert header == "frame,id,time,x,y,orientation"


def test_csv_round_trip_periodic_keeps_unwrapped_positions(tmp_path):
    _, t = periodic_run(steps=200)
    out = write_csv(t, tmp_path / "p.csv")
    back = read_csv(out)
    assert back.is_unwrapped and back.periodic_x == (0.0, 16.0)
    np.testing.assert_array_equal(back.x, t.unwrapped().x)
    np.testing.assert_allclose(back.wrapped().x, t.x, atol=1e-12)


def test_output_errors_are_one_line(tmp_path):
    t = small_table()
    out = tmp_path / "a.sqlite"
    write_jupedsim_sqlite(t, out)
    before = out.read_bytes()
    for writer in (write_jupedsim_sqlite, write_csv):
        target = out if writer is write_jupedsim_sqlite else tmp_path / "a.csv"
        if writer is write_csv:
            target.write_text("keep me")
            before_csv = target.read_bytes()
        with pytest.raises(ExportError) as e:
            writer(t, target)
        assert "exists; give --overwrite (overwrite=True)" in str(e.value) and "\n" not in str(e.value)
        assert isinstance(e.value, OSError)
    assert out.read_bytes() == before and (tmp_path / "a.csv").read_bytes() == before_csv
    write_jupedsim_sqlite(t, out, overwrite=True)
    write_csv(t, tmp_path / "a.csv", overwrite=True)
    assert (tmp_path / "a.csv").read_text().startswith("#")
    with pytest.raises(ExportError, match=r"directory .*nowhere does not exist"):
        write_csv(t, tmp_path / "nowhere" / "a.csv")
    with pytest.raises(ExportError, match="is a directory"):
        write_csv(t, tmp_path)
    # nothing but the outputs is left behind (no temporary files)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "a.sqlite"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_unwritable_directory_is_one_clear_error(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(ExportError, match="is not writable"):
            write_csv(small_table(), ro / "a.csv")
    finally:
        ro.chmod(0o700)


def test_empty_or_geometry_less_tables_are_refused(tmp_path):
    with pytest.raises(TrajectoryError, match="no walkable area"):
        write_jupedsim_sqlite(small_table(area=None), tmp_path / "a.sqlite")
    empty = small_table(frame=[], id=[], x=[], y=[], orientation=[])
    with pytest.raises(TrajectoryError, match="expected at least one row"):
        write_csv(empty, tmp_path / "a.csv")
    assert not list(tmp_path.iterdir())


# --------------------------------------------------------------------------- run hooks
def test_run_hooks_write_headless_trajectories(tmp_path):
    """What ``ped-sim run --headless --trajectories OUT`` does (commands.*)."""
    out = tmp_path / "run.sqlite"
    commands.check_run_output(out, 5.0)
    sc = load_scenario("default")
    run = ScenarioRun(sc, parallel=False)
    rec = commands.recorder_for(run, 5.0)
    run.advance(3.0)
    res = commands.write_headless(rec, sc, out)
    assert Path(res["trajectories"]).is_file() and res["trajectory_rows"] > 0
    with sqlite3.connect(out) as con:
        fps = float(con.execute("SELECT value FROM metadata WHERE key='fps'").fetchone()[0])
    assert fps == pytest.approx(5.0) == res["trajectory_rate"]
    with pytest.raises(ExportError, match="exists"):
        commands.check_run_output(out, 5.0)
    commands.check_run_output(out, 5.0, overwrite=True)
    with pytest.raises(TrajectoryError, match=r"\.sqlite, \.db or \.csv"):
        commands.check_run_output(tmp_path / "run.txt", 5.0)
    for bad in (0.0, -1.0, math.nan, 1001.0):
        with pytest.raises(TrajectoryError, match=r"--trajectory-rate: expected a number "
                                                  r"in \(0, 1000\]"):
            commands.check_run_output(tmp_path / "x.csv", bad)


def test_run_command_writes_trajectories_headless(tmp_path, capsys):
    """``ped-sim run --headless --trajectories OUT`` as the user runs it."""
    import json

    from ped_sim_ros.cli.main import main
    out = tmp_path / "default.sqlite"
    argv = ["run", "default", "--headless", "--duration", "3", "--trajectories", str(out),
            "--json"]
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["trajectories"] == str(out) and res["trajectory_rate"] == pytest.approx(10.0)
    pedpy = pytest.importorskip("pedpy")
    data = pedpy.load_trajectory_from_jupedsim_sqlite(trajectory_file=out)
    # frame 0 (the initial crowd) and one every 0.1 s for 3 s
    assert data.frame_rate == pytest.approx(10.0)
    assert sorted(data.data.frame.unique()) == list(range(31))
    assert len(data.data) == res["trajectory_rows"]
    # an existing output is refused before anything runs (nothing on stdout), one line
    assert main(argv) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.startswith("error: ") and "exists" in cap.err
    assert len(cap.err.strip().splitlines()) == 1
    assert main(argv + ["--overwrite", "--trajectory-rate", "5"]) == 0
    assert json.loads(capsys.readouterr().out)["trajectory_rate"] == pytest.approx(5.0)
    for extra, text in ((["--trajectory-rate", "0"], "--trajectory-rate: expected"),
                        (["--trajectories", str(tmp_path / "a.txt")], ".sqlite, .db or .csv"),
                        (["--trajectories", str(tmp_path / "a.csv"), "--record",
                          str(tmp_path / "a.csv")], "another file than the --record")):
        assert main(argv + extra) == 2
        cap = capsys.readouterr()
        assert cap.out == "" and text in cap.err and len(cap.err.strip().splitlines()) == 1


def test_run_command_refuses_trajectories_of_the_lattice_model(tmp_path, capsys):
    from ped_sim_ros.cli.main import main
    assert main(["run", "nondirected", "--trajectories", str(tmp_path / "t.sqlite")]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and "lattice model" in cap.err and "--trajectories" in cap.err
    assert len(cap.err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_write_failure_leaves_no_file_and_one_line(tmp_path, monkeypatch):
    # as root (CI) no directory is read-only: make the creation of the output fail
    def refuse(*a, **k):
        raise PermissionError(13, "Permission denied")
    monkeypatch.setattr(writers.tempfile, "mkstemp", refuse)
    with pytest.raises(ExportError) as e:
        write_jupedsim_sqlite(small_table(), tmp_path / "a.sqlite")
    assert str(e.value) == f"{tmp_path / 'a.sqlite'}: cannot write: Permission denied"
    assert not list(tmp_path.iterdir())


# --------------------------------------------------------------------------- MCAP decoding
def test_cloud_decoder_reads_the_package_encoder_and_refuses_bad_bytes():
    from ped_sim_ros.ros import cdr
    from ped_sim_ros.trajectories.mcap_source import decode_cloud, decode_pose_array
    rng = np.random.default_rng(2)
    xy = rng.uniform(-50, 50, (37, 2))
    vxy = rng.normal(0, 1, (37, 2))
    ids = rng.choice(10_000, 37, replace=False)
    stamp, f = decode_cloud(cdr.pointcloud2((12, 345), "map_frame", xy, vxy, ids))
    assert stamp == 12 * 10 ** 9 + 345
    assert f["id"].tolist() == ids.tolist()
    np.testing.assert_array_equal(f["x"], xy[:, 0].astype(np.float32))
    np.testing.assert_array_equal(f["vy"], vxy[:, 1].astype(np.float32))
    yaw = rng.uniform(-3.1, 3.1, 37)
    s2, pos, got = decode_pose_array(cdr.pose_array((1, 2), "m", xy, yaw))
    assert s2 == 10 ** 9 + 2
    np.testing.assert_array_equal(pos, xy)
    np.testing.assert_allclose(got, yaw, atol=1e-12)
    msg = cdr.pointcloud2((0, 0), "map", xy, vxy, ids)
    with pytest.raises(TrajectoryError, match="message ends at byte"):
        decode_cloud(msg[: len(msg) // 2])
    with pytest.raises(TrajectoryError, match="expected little-endian plain CDR"):
        decode_cloud(b"\x00\x00" + msg[2:])
    empty = decode_cloud(cdr.pointcloud2((0, 0), "map", np.zeros((0, 2)), np.zeros((0, 2)),
                                         np.zeros(0, np.int64)))[1]
    assert len(empty["x"]) == 0


def test_garbage_recording_is_one_clear_error(tmp_path):
    from ped_sim_ros.trajectories import read_mcap
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all" * 10)
    with pytest.raises(TrajectoryError, match="not a readable MCAP recording") as e:
        read_mcap(bad)
    assert "\n" not in str(e.value)
    with pytest.raises(TrajectoryError, match="no such file"):
        read_mcap(tmp_path / "missing.mcap")
