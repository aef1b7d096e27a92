"""Trajectory export from a real recording (issue 16): the ROS system runs the periodic
lanes corridor in-process and records it to MCAP (``run_system(record=...)``, the path
of ``ped-sim run --record``); the file is exported and read back with PedPy, and
compared with the recording as an independent reader (mcap-ros2-support) decodes it."""
from __future__ import annotations

import json
import os
import shutil
import sqlite3

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from ped_sim_ros.scenario import bundled, load_scenario  # noqa: E402
from ped_sim_ros.trajectories import commands, read_mcap, write_jupedsim_sqlite  # noqa: E402
from ped_sim_ros.trajectories.mcap_source import (McapTruncatedWarning,  # noqa: E402
                                                  decode_cloud)

DURATION = 10.0     # s of sim time: a quarter of the 150 walkers cross the seam at 50 m


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    from ped_sim_ros.ros.system import run_system
    path = tmp_path_factory.mktemp("rec") / "lanes.mcap"
    out = run_system(bundled("lanes"), duration=DURATION, record=str(path))
    assert out["recorded"]["/pedestrians_cloud"] > DURATION * 10
    return path


def independent_frames(path):
    """{stamp ns: (ids, x, y, vx, vy, yaw)} decoded by mcap_ros2 (last message per stamp,
    as the exporter documents), yaw from the PoseArray's quaternion."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    clouds, poses, raw = {}, {}, []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages(
                topics=["/pedestrians_cloud", "/pedestrians"], log_time_order=False):
            stamp = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
            if channel.topic == "/pedestrians":
                q = np.array([[p.orientation.z, p.orientation.w] for p in msg.poses])
                poses[stamp] = 2 * np.arctan2(q[:, 0], q[:, 1]) if len(q) else np.zeros(0)
                continue
            names = [fd.name for fd in msg.fields]
            dt = np.dtype({"names": names, "formats": ["<f4"] * 5 + ["<u4"],
                           "offsets": [fd.offset for fd in msg.fields],
                           "itemsize": msg.point_step})
            a = np.frombuffer(bytes(msg.data), dtype=dt)
            clouds[stamp] = (a["id"].astype(np.int64), a["x"], a["y"], a["vx"], a["vy"])
            raw.append(message.data)
    return {s: (*clouds[s], poses[s]) for s in clouds}, raw


def test_cloud_and_pose_decoders_match_mcap_ros2(recording):
    frames, raw = independent_frames(recording)
    assert len(raw) > DURATION * 10
    by_stamp = {}
    for data in raw:
        stamp, f = decode_cloud(data)
        by_stamp[stamp] = f
    assert sorted(by_stamp) == sorted(frames)
    for stamp, (ids, x, y, vx, vy, _) in frames.items():
        f = by_stamp[stamp]
        assert f["id"].tolist() == ids.tolist()
        for name, ref in (("x", x), ("y", y), ("vx", vx), ("vy", vy)):
            np.testing.assert_array_equal(f[name], ref)


def test_recorded_run_round_trips_through_pedpy(recording, tmp_path):
    pedpy = pytest.importorskip("pedpy")
    sc = load_scenario(bundled("lanes"))
    L = sc.world.size[0]
    frames, _ = independent_frames(recording)
    stamps = np.array(sorted(frames))
    assert np.all(np.diff(stamps) == np.diff(stamps)[0])        # 20 Hz, no gap
    traj = read_mcap(recording, scenario=sc)
    out = write_jupedsim_sqlite(traj, tmp_path / "lanes.sqlite")
    data = pedpy.load_trajectory_from_jupedsim_sqlite(trajectory_file=out)
    area = pedpy.load_walkable_area_from_jupedsim_sqlite(trajectory_file=out)
    df = data.data.sort_values(["frame", "id"])
    # same number of frames and agents as the recording (PedPy sees the frames that
    # hold walkers: here the node published its frames at t = 0 before the crowd was
    # placed; JuPedSim's frame_data lists every frame)
    with_walkers = [s for s in stamps if len(frames[s][0])]
    assert len(with_walkers) >= len(stamps) - 1
    assert df.frame.nunique() == len(with_walkers)
    assert df.frame.max() == len(stamps) - 1
    with sqlite3.connect(out) as con:
        assert con.execute("SELECT count(*) FROM frame_data").fetchone()[0] == len(stamps)
    ids = np.unique(np.concatenate([frames[s][0] for s in stamps]))
    assert np.array_equal(np.unique(df.id), ids)
    assert data.frame_rate == pytest.approx(1e9 / (stamps[1] - stamps[0]))
    # positions equal to the recorded float32 values: exactly, once x is wrapped back
    # into the corridor (the file holds continuous tracks)
    for f, s in enumerate(stamps):
        ids_s, x, y, _, _, yaw = frames[s]
        rows = df[df.frame == f]
        order = np.argsort(ids_s)
        assert rows.id.tolist() == ids_s[order].tolist()
        xw = np.mod(rows.x.to_numpy(), L)
        np.testing.assert_array_equal(xw, x[order].astype(np.float64))
        np.testing.assert_array_equal(rows.y.to_numpy(), y[order].astype(np.float64))
    # continuous tracks: some walker went through the seam, none jumps in the file
    raw_order = np.lexsort((traj.frame, traj.id))
    same = np.diff(traj.id[raw_order]) == 0
    assert np.abs(np.diff(traj.x[raw_order])[same]).max() > L / 2
    u = df.sort_values(["id", "frame"])
    step = np.diff(u.x.to_numpy())[np.diff(u.id.to_numpy()) == 0]
    p = sc.social_force
    assert np.abs(step).max() <= p.max_speed_factor * p.speed_max / data.frame_rate
    assert pedpy.is_trajectory_valid(traj_data=data, walkable_area=area)
    # the heading is the PoseArray's
    ts = traj.select(traj.frame == len(stamps) // 2)
    ids_s, *_, yaw = frames[stamps[len(stamps) // 2]]
    np.testing.assert_allclose(ts.orientation, yaw[np.argsort(ids_s)], atol=1e-12)


def test_truncated_recording_gives_the_frames_before_the_cut(recording, tmp_path):
    full = read_mcap(recording)
    cut = tmp_path / "cut.mcap"
    data = recording.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.warns(McapTruncatedWarning, match="cut short"):
        part = read_mcap(cut)
    assert 2 <= part.n_frames < full.n_frames
    common = full.select(full.frame < part.n_frames)
    np.testing.assert_array_equal(part.x, common.x)
    np.testing.assert_array_equal(part.id, common.id)


def test_export_command(recording, tmp_path, capsys):
    from ped_sim_ros.cli.main import main
    out = tmp_path / "lanes.csv"
    # the spelling: the format between the recording and the output
    argv = ["export", str(recording), "--format", "csv", str(out), "--scenario",
            bundled("lanes"), "--every", "2"]
    assert main(argv) == 0
    assert "wrote" in capsys.readouterr().out
    text = out.read_text().splitlines()
    assert "# positions: unwrapped" in text and "# frame_rate: 10.0" in text
    assert main(argv) == 2                              # exists: refused, one line
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "exists" in err and "\n" not in err
    assert main(argv + ["--overwrite"]) == 0
    capsys.readouterr()
    assert main(["export", str(recording), str(tmp_path / "l.sqlite"), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["frames"] > 0 and res["walkers"] == 150
    with sqlite3.connect(tmp_path / "l.sqlite") as con:
        geo = con.execute("SELECT value FROM metadata WHERE key = "
                          "'ped_sim_ros.geometry'").fetchone()[0]
    assert geo == "map extent"          # no scenario: the recorded map's extent
    for argv, text in (
            (["export", str(tmp_path / "none.mcap"), str(tmp_path / "x.csv")], "no such file"),
            (["export", str(recording), str(tmp_path / "x.txt")], ".sqlite, .db or .csv"),
            (["export", str(recording), str(tmp_path / "no" / "x.csv")], "does not exist"),
            (["export", str(recording), str(tmp_path / "x.csv"), "--every", "0"],
             "every: expected an integer in 1..100000")):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error: ") and text in err and "\n" not in err, err
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "x.txt").exists()
    # a recording cut short is exported up to the cut, the warning one line on stderr
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(recording.read_bytes()[: recording.stat().st_size // 2])
    assert main(["export", str(cut), str(tmp_path / "cut.csv")]) == 0
    err = capsys.readouterr().err.strip()
    assert err.startswith("warning: ") and "cut short" in err and "\n" not in err, err


def test_run_hooks_export_the_ros_run_recording(recording, tmp_path):
    """What ``ped-sim run --trajectories OUT`` does in ROS mode (commands.*)."""
    tmp = commands.temporary_record_path()                # no --record: a temporary file
    assert tmp.endswith(".mcap") and not os.path.exists(tmp)
    shutil.copy(recording, tmp)                           # stands in for run_system's
    res = commands.write_from_recording(tmp, load_scenario("lanes"), tmp_path / "t.sqlite",
                                        5.0, temporary=True)
    assert not os.path.exists(tmp)                        # the temporary one is removed
    with sqlite3.connect(res["trajectories"]) as con:
        fps = float(con.execute("SELECT value FROM metadata WHERE key='fps'").fetchone()[0])
    assert fps == pytest.approx(5.0)                      # 20 Hz recording, every 4th


def test_run_command_writes_trajectories_in_ros_mode(tmp_path, capsys, monkeypatch):
    """``ped-sim run S --trajectories OUT`` with the ROS nodes: the run is recorded to a
    temporary MCAP, exported at the asked rate and the temporary file removed. The
    temporary directory is the test's own, so other runs on the machine cannot add
    files to what is compared."""
    import glob
    import tempfile

    from ped_sim_ros.cli.main import main
    own_tmp = tmp_path / "tmp"
    own_tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(own_tmp))
    pattern = os.path.join(tempfile.gettempdir(), "ped_sim_run_*.mcap")
    before = set(glob.glob(pattern))
    out = tmp_path / "lanes.csv"
    assert main(["run", "lanes", "--duration", "2", "--trajectories", str(out),
                 "--trajectory-rate", "5", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["mode"] == "ros" and res["trajectories"] == str(out)
    assert set(glob.glob(pattern)) == before               # the temporary one is gone
    text = out.read_text().splitlines()
    assert "# frame_rate: 5.0" in text and "# positions: unwrapped" in text
    rows = [ln for ln in text if ln and not ln.startswith("#")][1:]
    assert len(rows) == res["trajectory_rows"] > 0
    # with --record the recording is kept and exported
    rec = tmp_path / "lanes.mcap"
    assert main(["run", "lanes", "--duration", "1", "--record", str(rec), "--trajectories",
                 str(tmp_path / "l.sqlite"), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert rec.is_file() and res["record"] == str(rec)
    assert (tmp_path / "l.sqlite").is_file()
