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
        (["--record", str(scen), "--overwrite"], "that is an input"),
        (["--picture", str(scen), "--overwrite"], "that is an input"),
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


def _refused(capsys, *argv) -> str:
    """``ped-sim argv`` in this process: exit 2 and the one line it printed."""
    assert main(list(argv)) == 2, argv
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


def test_every_command_refuses_outputs_it_would_destroy_or_cannot_write(tmp_path, capsys):
    """experiment --out, sweep-d --plot, bench --plot: an existing output only with
    --overwrite, never an input, a directory for a file / a file for a directory, a
    missing or unwritable directory: one line, exit 2, before any work, nothing
    changed."""
    old = tmp_path / "old.png"
    old.write_bytes(b"keep me")
    full = tmp_path / "results"
    full.mkdir()
    (full / "lanes.png").write_bytes(b"keep me too")
    (tmp_path / "results.md").write_text("# the page\n")
    scen = tmp_path / "lattice.yaml"
    scen.write_text((Path(ROOT) / "config" / "nondirected.yaml").read_text())
    bench_json = tmp_path / "bench.json"
    bench_json.write_text("{}")
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    cases = [
        (["experiment", "lanes", "--out", str(old)], "is a file; expected a directory"),
        (["experiment", "lanes", "--out", str(full)], "exists and holds files"),
        (["experiment", "lanes", "--out", str(old / "x")], "is a file; expected a dir"),
        (["sweep-d", "--scenario", str(scen), "--plot", str(old)], "exists; give --overwrite"),
        (["sweep-d", "--scenario", str(scen), "--plot", str(tmp_path)], "is a directory"),
        (["sweep-d", "--scenario", str(scen), "--plot", str(tmp_path / "no" / "x.png")],
         "does not exist"),
        (["sweep-d", "--scenario", str(scen), "--plot", str(scen), "--overwrite"],
         "that is an input"),
        (["bench", "--from", str(bench_json), "--plot", str(old)], "exists; give --overwrite"),
        (["bench", "--from", str(bench_json), "--plot", str(bench_json), "--overwrite"],
         "that is an input"),
    ]
    if os.geteuid() != 0:              # root writes anywhere: no unwritable directory
        cases += [(["experiment", "lanes", "--out", str(locked / "new")], "is not writable"),
                  (["sweep-d", "--scenario", str(scen), "--plot", str(locked / "x.png")],
                   "is not writable")]
    for argv, why in cases:
        line = _refused(capsys, *argv)
        assert why in line and argv[argv.index("--out" if "--out" in argv else "--plot") + 1] \
            in line, (argv, line)
    assert old.read_bytes() == b"keep me" and (full / "lanes.png").read_bytes() == \
        b"keep me too" and bench_json.read_text() == "{}"
    assert scen.read_text() == (Path(ROOT) / "config" / "nondirected.yaml").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["old.png", "results", "results.md", "lattice.yaml", "bench.json", "locked"])


def test_way_system_study_refuses_outputs_it_would_destroy(tmp_path, capsys):
    """``python -m ped_sim_ros.studies.way_systems``: the same output rule as ped-sim's
    commands (an existing --json or --picture only with --overwrite, never the scenario,
    a --pictures directory holding files only with --overwrite); a malformed --set is one
    line. Exit 2 before any run, nothing changed."""
    from ped_sim_ros.studies.way_systems.__main__ import main as way_main
    old = tmp_path / "rows.json"
    old.write_text("[]")
    pics = tmp_path / "pics"
    pics.mkdir()
    (pics / "a.png").write_bytes(b"keep")
    scen = tmp_path / "tri.yaml"
    scen.write_text((Path(ROOT) / "config" / "triangle.yaml").read_text())
    cases = [(["sweep", "--json", str(old)], "exists; give --overwrite"),
             (["sweep", "--pictures", str(pics)], "exists and holds files"),
             (["sweep", "--pictures", str(old)], "is a file; expected a directory"),
             (["sweep", "--set", "sigma=wide"], "--set sigma=wide: expected key=number"),
             (["run", str(scen), "--picture", str(scen), "--overwrite"], "that is an input")]
    for argv, why in cases:
        assert way_main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and why in err[0], (argv, err)
    assert old.read_text() == "[]" and (pics / "a.png").read_bytes() == b"keep"
    assert scen.read_text() == (Path(ROOT) / "config" / "triangle.yaml").read_text()


def test_experiment_all_refuses_an_existing_page(tmp_path):
    """``experiment all --out DIR`` writes DIR.md too: an existing page is refused
    without --overwrite, before any run (DIR itself is new and empty)."""
    (tmp_path / "results").mkdir()
    (tmp_path / "results.md").write_text("# the page\n")
    out = subprocess.run([sys.executable, "-m", "ped_sim_ros.cli", "experiment", "all",
                          "--out", str(tmp_path / "results")], capture_output=True,
                         text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "results.md: exists; give --overwrite" in out.stderr, out.stderr
    assert (tmp_path / "results.md").read_text() == "# the page\n"


def test_run_never_writes_over_its_map(tmp_path, capsys):
    """The scenario's Nav2 map (its YAML and its image) is an input too: refused as an
    output even with --overwrite."""
    import shutil
    shutil.copytree(Path(ROOT) / "config" / "maps", tmp_path / "maps")
    shutil.copy(Path(ROOT) / "config" / "map_room.yaml", tmp_path / "map_room.yaml")
    before = {p.name: p.read_bytes() for p in (tmp_path / "maps").iterdir()}
    for flag, target in (("--picture", "room.pgm"), ("--record", "room.yaml")):
        line = _refused(capsys, "run", str(tmp_path / "map_room.yaml"), flag,
                        str(tmp_path / "maps" / target), "--overwrite")
        assert "that is an input" in line and target in line, line
    assert {p.name: p.read_bytes() for p in (tmp_path / "maps").iterdir()} == before
