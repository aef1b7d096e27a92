"""``ped-sim run`` in ROS mode as a ROS process (issue 11): real time by default, the
run's length from ``--duration`` over the scenario's ``duration`` (neither: until a
signal, test_shutdown.py), ``--ros-args`` reaching both nodes (namespace, ``-p``,
``--params-file``), bad ROS arguments one line and exit 2.

Each run is the command as a user types it (``python -m ped_sim_ros.cli run ... --json``)
in its own namespace and with its own clock topic, so that nothing else in the test
session's ROS domain sees it.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("rclpy")
pytestmark = [pytest.mark.ros, pytest.mark.slow]

SCENARIO = """
name: run_test
seed: 4
%s
world:
  bounds: [0, 0, 20, 10]
  walls: [[[0, 0], [20, 0]], [[0, 10], [20, 10]]]
flows:
  - name: east
    source: {rect: [0.5, 1, 3, 9]}
    goals: [{rect: [17, 1, 19.5, 9]}]
    initial: 3
    rate: 1.0
    process: regular
"""


def run(tmp_path, name: str, duration_line: str, *args: str, timeout=240):
    path = tmp_path / f"{name}.yaml"
    path.write_text(SCENARIO % duration_line)
    ns = f"/{name}"
    cmd = [sys.executable, "-m", "ped_sim_ros.cli", "run", str(path), "--json", *args]
    if "--ros-args" not in args:
        cmd.append("--ros-args")
    cmd += ["-r", f"__ns:={ns}", "-p", f"clock_topic:={ns}/clock"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                         env=dict(os.environ, PYTHONUNBUFFERED="1"))
    return out, ns


def result(out) -> dict:
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    assert "Traceback" not in out.stderr
    return json.loads(out.stdout[out.stdout.index("{"):])


def test_real_time_by_default_and_duration_wins_over_the_scenarios(tmp_path):
    """The file says 300 s, --duration 3 s: 3 s of sim time at real time."""
    rec = tmp_path / "rt_default.mcap"
    out, ns = run(tmp_path, "rt_default", "duration: 300", "--duration", "3",
                  "--record", str(rec))
    res = result(out)
    assert res["sim_time"] == pytest.approx(3.0, abs=1e-6)
    assert res["stopped_by"] is None
    # the default factor is the node's, 1: 3 s of sim time took about 3 s (the shared
    # machine stretches a run, it cannot shrink it: at "as fast as possible" these 60
    # steps of a few walkers take well under 0.5 s)
    assert 0.7 <= res["real_time_factor_achieved"] <= 1.1, res
    # the namespace of --ros-args moved every topic of the simulation node (and the
    # clock, set with -p clock_topic) but /diagnostics, absolute by convention (what
    # the diagnostic aggregator reads); the recording has them all
    assert res["published"][f"{ns}/pedestrians"] == res["frames"] > 0
    assert res["published"][f"{ns}/clock"] >= 60
    assert all(t.startswith(f"{ns}/") or t == "/diagnostics" for t in res["recorded"]), \
        res["recorded"]


def test_the_scenarios_duration_ends_the_run_and_the_factor_is_taken(tmp_path):
    out, _ = run(tmp_path, "scenario_duration", "duration: 4", "--real-time-factor", "0")
    res = result(out)
    assert res["sim_time"] == pytest.approx(4.0, abs=1e-6)
    assert res["real_time_factor_achieved"] > 2.0          # as fast as possible: not 1
    # regular 1/s from t0 with 3 initial: 3 + arrivals at 0, 1, 2, 3, 4 s
    assert res["spawned"] == 3 + 5


def test_ros_args_parameters_and_params_file_reach_the_simulation_node(tmp_path):
    """-p publish_rate:=10.0 on the command line, real_time_factor from a parameter file
    keyed as the installed one (/**/ped_sim): 10 frames per sim second, as fast as
    possible."""
    params = tmp_path / "params.yaml"
    params.write_text("/**/ped_sim:\n  ros__parameters:\n    real_time_factor: 0.0\n"
                      "    publish_rate: 50.0\n")
    out, ns = run(tmp_path, "ros_args", "duration: 5", "--ros-args",
                  "--params-file", str(params), "-p", "publish_rate:=10.0")
    res = result(out)
    assert res["sim_time"] == pytest.approx(5.0, abs=1e-6)
    assert res["real_time_factor_achieved"] > 2.0           # the file's 0 was taken
    # -p after --params-file wins (rcl: the last rule for a name): 10 Hz, not 50 or 20;
    # one frame at the start (the paused node's first), then one per 0.1 s of 5 s
    assert res["frames"] == pytest.approx(1 + 50, abs=2), res["frames"]


def test_bad_ros_arguments_are_one_line_and_exit_2(tmp_path):
    out, _ = run(tmp_path, "bad_args", "duration: 5", "--ros-args", "-p", "publish_rate")
    assert out.returncode == 2, out.stdout + out.stderr
    assert "Traceback" not in out.stderr
    err = [ln for ln in out.stderr.splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and "bad ROS arguments" in err[0] and "publish_rate" in err[0]
    out, _ = run(tmp_path, "bad_type", "duration: 5", "--ros-args", "-p",
                 "publish_rate:=10")                  # an integer for a double
    assert out.returncode == 2 and "Traceback" not in out.stderr
    err = [ln for ln in out.stderr.splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and "publish_rate" in err[0] and "DOUBLE" in err[0]
