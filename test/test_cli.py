"""The ``ped-sim`` command: every bundled scenario validates and runs headless."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ped_sim_ros.cli.main import main
from ped_sim_ros.scenario import list_bundled, load_scenario

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SOCIAL = [n for n in list_bundled() if load_scenario(n).model == "social_force"]


@pytest.mark.parametrize("name", list_bundled())
def test_check_prints_summary(name, capsys):
    assert main(["check", name]) == 0
    out = capsys.readouterr().out
    assert load_scenario(name).name in out


@pytest.mark.parametrize("name", SOCIAL)
def test_bundled_scenario_runs_headless_and_draws(name, tmp_path, capsys):
    pic = tmp_path / f"{name}.png"
    sc = load_scenario(name)
    # long enough that the scenario brings in walkers: its initial crowd, or at least
    # ~20 expected arrivals of its flows (the runs are seeded, so this is deterministic)
    rate = sum(f.rate for f in sc.flows)
    has_initial = any(f.initial for f in sc.flows)
    duration = 4.0 if has_initial else round(min(60.0, max(4.0, 20.0 / max(rate, 1e-9))), 1)
    rc = main(["run", name, "--headless", "--duration", str(duration), "--picture",
                   str(pic), "--json"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert res["sim_time"] == pytest.approx(duration, abs=0.051)
    assert res["walkers_total"] > 0
    # the border repulsion (Eq4) keeps walkers off the walls: in these runs the crossing
    # guard (core/borders.py guard_crossings) never has to cancel a step (measured: 0 in
    # every bundled scenario)
    assert res["blocked_steps"] == 0
    # a real PNG, not an empty file
    with open(pic, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert pic.stat().st_size > 5000


def test_malformed_scenario_is_one_clear_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nduration: 10\nworld: {bounds: [0, 0, 10, 10]}\n"
                   "flows:\n  - name: a\n    source: {rect: [1, 1, 2, 2]}\n"
                   "    goals: [{rect: [8, 8, 9, 9]}]\n    rate: -2\n")
    out = subprocess.run([sys.executable, "-m", "ped_sim_ros.cli", "check", str(bad)],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2
    err = out.stderr.strip()
    assert "Traceback" not in err
    assert len(err.splitlines()) == 1
    assert str(bad) in err and "flows[0].rate" in err and "expected" in err


def test_duration_off_the_step_grid_ends(capsys):
    """4.17 s with dt = 0.05 s: the run ends after round(4.17/0.05) = 83 steps (it once
    looped for ever on the last fraction of a step)."""
    assert main(["run", "default", "--headless", "--duration", "4.1666", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["sim_time"] == pytest.approx(83 * 0.05, abs=1e-6)


def test_bad_duration_refused(capsys):
    assert main(["run", "default", "--headless", "--duration", "-1"]) == 2
    assert "--duration" in capsys.readouterr().err


def _run_cli(*args):
    return subprocess.run([sys.executable, "-m", "ped_sim_ros.cli", "run", *args],
                          capture_output=True, text=True, timeout=120)


def test_run_refuses_outputs_it_would_not_write_or_would_destroy(tmp_path):
    """Issue 12, output paths: every refusal is one line, exit 2, nothing written or
    lost. The scenario file itself is never overwritten, even with --overwrite."""
    scen = tmp_path / "lanes.yaml"
    scen.write_text((Path(__file__).parent.parent / "config" / "lanes.yaml").read_text())
    before = scen.read_bytes()
    exists = tmp_path / "old.png"
    exists.write_bytes(b"keep me")
    cases = [
        (["--record", str(scen), "--overwrite"], "scenario file"),
        (["--picture", str(scen), "--overwrite"], "scenario file"),
        (["--picture", str(exists)], "exists; give --overwrite"),
        (["--picture", str(tmp_path / "no" / "such" / "x.png")], "does not exist"),
        (["--record", str(tmp_path)], "is a directory"),
        (["--headless", "--record", str(tmp_path / "r.mcap")], "nothing would be recorded"),
    ]
    for extra, why in cases:
        proc = _run_cli(str(scen), "--duration", "1", *extra)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2, (extra, proc.stderr)
        assert len(lines) == 1 and why in lines[0] and "Traceback" not in proc.stderr, \
            (extra, proc.stderr)
    assert scen.read_bytes() == before and exists.read_bytes() == b"keep me"
    assert not (tmp_path / "r.mcap").exists()


def test_run_lattice_refuses_record(tmp_path):
    proc = _run_cli("nondirected", "--record", str(tmp_path / "l.mcap"))
    assert proc.returncode == 2 and "lattice model" in proc.stderr, proc.stderr
    assert not (tmp_path / "l.mcap").exists()


def test_headless_says_it_does_not_simulate_robots(tmp_path):
    """A scenario's robots need the ROS node (cmd_vel): --headless says so instead of
    dropping them silently, and still runs the crowd."""
    scen = tmp_path / "r.yaml"
    scen.write_text(
        "name: robot_headless\nduration: 1\nworld:\n  bounds: [0, 0, 20, 10]\n"
        "flows:\n  - name: east\n    source: {rect: [0.5, 1, 2, 9]}\n"
        "    goals: [{rect: [18, 1, 19.5, 9]}]\n    initial: 5\n"
        "robots:\n  - name: bot\n    start: [10, 5, 0]\n")
    proc = _run_cli(str(scen), "--headless", "--duration", "1")
    assert proc.returncode == 0, proc.stderr
    assert "robots: 1 robot(s)" in proc.stderr and "not simulated by --headless" in proc.stderr
