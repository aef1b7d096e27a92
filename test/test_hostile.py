"""Hostile scenario files (issue 12): every one is refused with one line, exit status 2.

The corpus is test/hostile/ (written by test/hostile/make_corpus.py, which also says
what each error line must contain) plus files made here: a directory, a missing file,
a file over the size limit and a map whose PGM header claims 16,000 x 16,000 pixels on
a sparse file of the full size (256 MB that take no disk; a reader that decodes it
needs ~3 GB).

Each file goes through ``ped-sim check`` and ``ped-sim run --headless --duration 2`` as
subprocesses under a 60 s timeout and a 4 GiB address-space cap (RLIMIT_AS). Why 4 GiB:
a normal run peaks at 340-550 MiB virtual headless and 840 MiB with the ROS nodes
(VmPeak, measured; numba/LLVM and the DDS threads reserve address space beyond the
~200 MiB they touch), so the cap leaves 5x headroom for a legitimate run while any
multi-GB allocation fails at once instead of pushing the shared 24 GiB machine into
swap. ``check`` runs for every file. ``run`` runs for RUN_SUBSET, one file of each kind
the issue names and of each stage that refuses (YAML, top level, world, map, flows,
trails, lattice, memory, the files made here): every corpus file is refused while the
scenario loads, and ``run`` loads through the same ``_load`` as ``check``, so the other
files would repeat that path at ~0.5 s of interpreter start each; what ``run`` checks
beyond the file (``--duration``, ``--seed``, the memory budget) has its own tests below.
Two processes at a time (the machine's 2 cores): ~160 processes, about a minute on an
idle machine.
"""
from __future__ import annotations

import concurrent.futures as cf
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ped_sim_ros.cli import main as cli
from ped_sim_ros.core.render import show
from ped_sim_ros.scenario import ScenarioError, limits, load_scenario, nav2_map, parse_yaml
from ped_sim_ros.scenario import scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "test" / "hostile"
sys.path.insert(0, str(CORPUS))
from make_corpus import EXPECT  # noqa: E402

TIMEOUT_S = 60
MEMORY_CAP = 4 * 2**30
COMMANDS = {"check": ["check"], "run": ["run", "--headless", "--duration", "2"]}
RUN_SUBSET = [
    "alias_bomb.yaml", "alias_bomb_flows.yaml", "nesting_2000_lists.yaml",
    "int_5000_digits.yaml", "binary_garbage.yaml", "empty.yaml", "yaml_nodes_100001.yaml",
    "seed_2_64.yaml", "duration_1e300.yaml", "bounds_1e9.yaml", "bounds_1e300.yaml",
    "bounds_nan.yaml", "walls_1e300.yaml", "obstacle_300_vertices.yaml",
    "map_header_16000.yaml", "map_png_20000.yaml", "map_yaml_bomb.yaml",
    "initial_1e9.yaml", "initial_5e6_200m2.yaml", "rate_1e9.yaml", "flows_10000.yaml",
    "destinations_300.yaml", "trail_resolution_001_km2.yaml", "lattice_size_1e5.yaml",
    "lattice_walkers_1e9.yaml", "lattice_steps_1e9.yaml", "lattice_walkers_1e5_work.yaml",
    "lattice_sites_1e8_memory.yaml", "memory_route_fields.yaml", "memory_ros_map.yaml",
]


def _cap_memory():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


MADE_HERE = ["a_directory", "missing", "over_1MiB", "map_16000_sparse"]


def _made_here(d: Path) -> dict[str, tuple[str, str]]:
    """Hostile inputs that are not committed: case -> (path, text the error must contain)."""
    out = {}
    (d / "a_directory.yaml").mkdir()
    out["a_directory"] = (str(d / "a_directory.yaml"), "directory")
    out["missing"] = (str(d / "missing" / "nothing.yaml"), "no such file")
    big = d / "over_1MiB.yaml"
    big.write_text("world: {bounds: [0, 0, 20, 10]}\ndescription: " + "x" * (2**20 + 10) + "\n")
    out["over_1MiB"] = (str(big), "bytes")
    # a map image whose header claims 16,000 x 16,000: a sparse file of the full size
    pgm = d / "huge.pgm"
    header = b"P5\n16000 16000\n255\n"
    with open(pgm, "wb") as f:
        f.write(header)
        f.truncate(len(header) + 16000 * 16000)
    (d / "huge.yaml").write_text("image: huge.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n"
                                 "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    sc = d / "map_16000_sparse.yaml"
    sc.write_text("world: {map: huge.yaml}\nflows:\n  - {source: {point: [1, 1]}, "
                  "direction: [1, 0], initial: 1}\n")
    out["map_16000_sparse"] = (str(sc), "cells")
    assert sorted(out) == sorted(MADE_HERE)
    return out


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """Every (case, command) run once, two at a time:
    {"cases": {case: (path, expected text)}, "out": {(case, command): (rc, stderr, s)}}."""
    cases = {name: (str(CORPUS / name), expect) for name, expect in EXPECT.items()}
    made = _made_here(tmp_path_factory.mktemp("hostile"))
    cases.update(made)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("PED_SIM_TRACEBACK", None)
    env.pop(limits.MEMORY_BUDGET_ENV, None)

    def one(job):
        case, cmd = job
        path = cases[case][0]
        argv = [sys.executable, "-m", "ped_sim_ros.cli", COMMANDS[cmd][0], path,
                *COMMANDS[cmd][1:]]
        t0 = time.perf_counter()
        try:
            p = subprocess.run(argv, capture_output=True, text=True, errors="replace",
                               timeout=TIMEOUT_S, cwd=ROOT, env=env, preexec_fn=_cap_memory)
            return job, (p.returncode, p.stderr, time.perf_counter() - t0)
        except subprocess.TimeoutExpired:
            return job, (None, "", time.perf_counter() - t0)

    jobs = [(case, "check") for case in sorted(cases)]
    jobs += [(case, "run") for case in RUN_SUBSET + sorted(made)]
    with cf.ThreadPoolExecutor(2) as ex:
        out = dict(ex.map(one, jobs))
    return {"cases": cases, "out": out}


def test_corpus_is_large_enough():
    # the tester used 60 files; ours covers each kind it names and more
    assert len(EXPECT) >= 60
    assert set(RUN_SUBSET) <= set(EXPECT)


CASES = [(c, "check") for c in sorted(EXPECT) + MADE_HERE] + \
    [(c, "run") for c in RUN_SUBSET + MADE_HERE]


@pytest.mark.slow
@pytest.mark.timeout(1200)  # the first case waits for the whole corpus (the fixture)
@pytest.mark.parametrize("case, command", CASES)
def test_hostile_file_is_one_line_exit_2(results, case, command):
    path, expect = results["cases"][case]
    rc, err, seconds = results["out"][(case, command)]
    assert rc is not None, f"{command} {path}: no answer within {TIMEOUT_S} s"
    lines = err.strip().splitlines()
    assert "Traceback" not in err, err[-2000:]
    assert rc == 2, (rc, err[-500:])
    assert len(lines) == 1, lines[:5]
    assert path in lines[0], lines[0]
    assert expect in lines[0], lines[0]
    assert lines[0].startswith("error: ")
    assert seconds < TIMEOUT_S


# --------------------------------------------------------------------------- YAML
def _laughs(levels: int) -> str:
    text = 'l0: &l0 "lol"\n'
    for i in range(1, levels + 1):
        text += f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]\n"
    return text


def test_alias_bomb_refused_legitimate_aliases_kept():
    with pytest.raises(ScenarioError, match="aliases"):
        parse_yaml(_laughs(12), "bomb.yaml")
    # 3 levels = 10 + 100 + 1000 + ... nodes: 1,110 through aliases, under the budget
    assert len(parse_yaml(_laughs(3), "ok.yaml")["l3"]) == 10
    # a goal shared by flows through an anchor validates as before
    sc = scenario_from_dict(parse_yaml(
        "world: {bounds: [0, 0, 20, 10]}\nflows:\n"
        "  - {name: a, source: {rect: [1, 1, 3, 9]}, goals: &g [{rect: [17, 1, 19, 9]}], initial: 2}\n"
        "  - {name: b, source: {rect: [1, 1, 3, 9]}, goals: *g, initial: 2}\n", "s.yaml"))
    assert sc.flows[0].goals == sc.flows[1].goals


def test_nesting_depth_bound_is_exact():
    n = limits.MAX_YAML_DEPTH - 1  # lists inside the top-level mapping
    assert parse_yaml("x: " + "[" * n + "]" * n, "ok.yaml") is not None
    deep = "x: " + "[" * (n + 1) + "]" * (n + 1)
    with pytest.raises(ScenarioError, match="nested at most"):
        parse_yaml(deep, "deep.yaml")


def test_recursive_alias_refused():
    with pytest.raises(ScenarioError, match="recursive"):
        parse_yaml("a: &a [1, *a]\n", "r.yaml")


class _CountingList(list):
    """A list that counts the elements handed out by iteration (shared counter)."""

    visits = [0]

    def __iter__(self):
        for x in list.__iter__(self):
            self.visits[0] += 1
            yield x


def test_show_visits_a_bounded_part_of_a_huge_value():
    # the alias bomb's shape: 10 references per level, 12 levels (10^12 leaves)
    v = _CountingList(["lol"] * 10)
    for _ in range(12):
        v = _CountingList([v] * 10)
    _CountingList.visits[0] = 0
    text = show(v, 60)
    assert len(text) <= 60
    # bounded by the text length and the depth, not by the size: 60 characters hold at
    # most ~30 elements; the depth limit stops the descent after 4 levels
    assert _CountingList.visits[0] <= 60
    deep = []
    x = deep
    for _ in range(5000):  # deeper than Python's recursion limit
        x.append([])
        x = x[0]
    assert show(deep) == "[[[[[...]]]]]"


# --------------------------------------------------------------------------- maps
def test_map_refused_from_the_header_before_decoding(tmp_path, monkeypatch):
    (tmp_path / "m.pgm").write_bytes(b"P5\n# a comment\n16000 16000\n255\n")  # no pixels
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n"
                                     "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    (tmp_path / "s.yaml").write_text("world: {map: m.yaml}\nflows:\n  - {source: {point: "
                                     "[1, 1]}, direction: [1, 0], initial: 1}\n")
    import ped_sim_ros.scenario.world_section as world_section

    def never(*a, **k):
        raise AssertionError("the map was decoded")
    monkeypatch.setattr(world_section, "load_nav2_map", never)
    with pytest.raises(ScenarioError, match=r"world\.map: .*at most 100000000 cells.*"
                                            r"16000 x 16000"):
        load_scenario(tmp_path / "s.yaml")
    assert nav2_map.image_size(tmp_path / "m.pgm") == (16000, 16000)


MAP_KEYS = "resolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\n" \
    "free_thresh: 0.196\n"


def _huge_map(d: Path) -> Path:
    """A Nav2 map whose PGM is 16,000 x 16,000 (256 MB of zeros, sparse on disk)."""
    header = b"P5\n16000 16000\n255\n"
    with open(d / "huge.pgm", "wb") as f:
        f.write(header)
        f.truncate(len(header) + 16000 * 16000)
    (d / "huge.yaml").write_text("image: huge.pgm\n" + MAP_KEYS)
    return d / "huge.yaml"


def test_nav2_map_reader_is_bounded_itself(tmp_path, monkeypatch):
    """scenario.nav2_map.load_nav2_map (what the node's map_file and every map user
    call, not only the scenario loader) reads its YAML with the budgets and sizes its image from
    the header before decoding: an alias bomb, a huge image and an oversized YAML are
    refused naming the file and the bound."""
    from ped_sim_ros.scenario import nav2_map as maps
    (tmp_path / "bomb.yaml").write_text("image: m.pgm\n" + MAP_KEYS + _laughs(12))
    with pytest.raises(maps.MapError, match=r"bomb\.yaml: line \d+: expected at most "
                                            r"10000 nodes expanded through aliases"):
        maps.load_nav2_map(tmp_path / "bomb.yaml")

    def never(*a, **k):
        raise AssertionError("the image was decoded")
    monkeypatch.setattr(maps, "read_map_image", never)
    with pytest.raises(maps.MapError, match=r"huge\.yaml: image: expected a map image of at "
                                            r"most 100000000 cells, got 16000 x 16000"):
        maps.load_nav2_map(_huge_map(tmp_path))
    (tmp_path / "big.yaml").write_text("image: m.pgm\n" + MAP_KEYS + "#" * limits.MAX_FILE_BYTES)
    with pytest.raises(maps.MapError, match="expected a map YAML of at most 1048576 bytes"):
        maps.load_nav2_map(tmp_path / "big.yaml")


@pytest.mark.ros
def test_sim_node_map_file_is_bounded(tmp_path):
    """``sim_node -p map_file:=...`` with a 16,000 x 16,000 image: one line naming
    map_file and the bound, exit 2, without decoding 256 MB."""
    pytest.importorskip("rclpy")
    _cap = _cap_memory if os.name == "posix" else None
    proc = subprocess.run([sys.executable, "-m", "ped_sim_ros.ros.sim_node", "--ros-args",
                           "-p", f"map_file:={_huge_map(tmp_path)}", "-r", "__ns:=/huge"],
                          capture_output=True, text=True, timeout=120, preexec_fn=_cap)
    lines = [x for x in proc.stderr.splitlines() + proc.stdout.splitlines()
             if x.startswith("sim_node:")]
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert len(lines) == 1 and "map_file" in lines[0] and "100000000 cells" in lines[0], lines


def test_lattice_study_reads_scenarios_through_the_bounded_reader(tmp_path):
    """The lattice study's own reader (sweep-d --scenario, run_lattice_scenario with a
    path) is the scenario loader: an alias bomb is refused while composing, with the
    file and the line (it was read by yaml.safe_load and then run)."""
    from ped_sim_ros.studies.nondirected import lattice_params_from_scenario
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("model: active_walker\nlattice: {D: 1.0}\n" + _laughs(12))
    with pytest.raises(ValueError, match=r"bomb\.yaml: line \d+: expected at most 10000 "
                                         r"nodes expanded through aliases"):
        lattice_params_from_scenario(str(bomb))
    assert lattice_params_from_scenario("nondirected").D > 0     # the bundled one still


# --------------------------------------------------------------------------- limits
def _one_flow(**kw) -> dict:
    f = {"name": "a", "source": {"rect": [1, 1, 3, 9]}, "goals": [{"rect": [17, 1, 19, 9]}],
         "initial": 10}
    f.update(kw)
    return {"world": {"bounds": [0, 0, 20, 10]}, "flows": [f]}


def test_bounds_are_inclusive_at_the_limit():
    # exactly at a bound is accepted, one past it refused (the numbers docs/limits.md lists)
    scenario_from_dict({**_one_flow(), "seed": limits.SEED_MAX})
    with pytest.raises(ScenarioError, match="seed"):
        scenario_from_dict({**_one_flow(), "seed": limits.SEED_MAX + 1})
    scenario_from_dict(_one_flow(rate=limits.MAX_RATE))
    with pytest.raises(ScenarioError, match=r"flows\[0\]\.rate"):
        scenario_from_dict(_one_flow(rate=limits.MAX_RATE * 1.001))
    # 2 x 8 m source = 16 m^2 free: 5.4 /m^2 -> 86 walkers
    scenario_from_dict(_one_flow(initial=86))
    with pytest.raises(ScenarioError, match="per m\\^2"):
        scenario_from_dict(_one_flow(initial=87))
    side = limits.MAX_WORLD_AREA ** 0.5
    d = _one_flow()
    d["world"]["bounds"] = [0, 0, side, side]
    scenario_from_dict(d)
    d["world"]["bounds"] = [0, 0, side * 1.001, side]
    with pytest.raises(ScenarioError, match="world.bounds: expected an area"):
        scenario_from_dict(d)
    with pytest.raises(ScenarioError, match="duration: expected at most 10000000"):
        scenario_from_dict({**_one_flow(), "duration": limits.MAX_STEPS * 0.05 * 1.01})
    scenario_from_dict({**_one_flow(), "duration": limits.MAX_STEPS * 0.05})


def test_segment_limit_on_python_data():
    # (a YAML file reaches the node limit first; scenarios built in Python do not)
    d = _one_flow()
    # two polylines, MAX_SEGMENTS + 1 segments together (each alone within the limit)
    line = [[float(i % 2), (0.5 * (i // 2)) % 10] for i in range(limits.MAX_SEGMENTS + 3)]
    d["world"]["walls"] = [line[: len(line) // 2], line[len(line) // 2:]]
    with pytest.raises(ScenarioError, match="segments in total"):
        scenario_from_dict(d)


def test_core_refuses_what_the_limits_refuse():
    """limits repeats the core's own bounds: the same numbers, checked on both sides."""
    from ped_sim_ros.core.lattice_params import LatticeParams
    from ped_sim_ros.core.params import TrailParams
    from ped_sim_ros.core.trail import TrailField
    with pytest.raises(ValueError, match="5e7 cells"):
        TrailField(TrailParams(enabled=True, resolution=1.0),
                   (0, 0, limits.MAX_TRAIL_CELLS // 1000 + 1, 1000))
    with pytest.raises(ScenarioError, match="trail.resolution"):
        scenario_from_dict({**_one_flow(), "trail": {"enabled": True, "resolution": 1.0},
                            "world": {"bounds": [0, 0, limits.MAX_TRAIL_CELLS // 1000 + 1,
                                                 1000]}})
    with pytest.raises(ValueError, match="1e8 sites"):
        LatticeParams(size=(10001, 10000))
    with pytest.raises(ValueError, match="n_walkers"):
        LatticeParams(n_walkers=limits.MAX_LATTICE_WALKERS + 1)
    from ped_sim_ros.ros import services
    assert services.MAX_MAP_CELLS == limits.MAX_MAP_CELLS


def test_ros_node_parameters_agree_with_the_limits():
    """The node's declared defaults and ranges are the numbers limits repeats (until the
    node imports them): headless and ROS runs accept the same seeds, walkers, goals."""
    from ped_sim_ros.ros.sim_node import PARAMETERS
    p = {d.name: d for d in PARAMETERS}
    assert p["seed"].lo == 0 and p["seed"].hi == limits.SEED_MAX
    assert p["max_walkers"].default == limits.MAX_WALKERS
    assert p["max_destinations"].default == limits.MAX_DESTINATIONS
    assert p["default_goal_radius"].hi == limits.MAX_GOAL_RADIUS
    assert p["map_resolution"].default == limits.ROS_MAP_RESOLUTION
    assert p["map_resolution"].lo == limits.MIN_MAP_RESOLUTION


def test_headless_run_caps_live_walkers_as_the_node_does():
    from ped_sim_ros.core.flows import FlowScheduler
    from ped_sim_ros.core.scenario_run import ScenarioRun
    sc = scenario_from_dict({"world": {"bounds": [0, 0, 40, 40]}, "flows": [
        {"source": {"rect": [1, 1, 39, 39]}, "direction": [1, 0], "initial": 40,
         "rate": 100.0, "process": "regular"}]})
    run = ScenarioRun(sc, max_walkers=50)
    run.advance(1.0)
    assert run.sim.state.n == 50
    # the same seeded schedule counted on its own: every walker beyond 50 was refused
    arrivals = sum(k for _, k in FlowScheduler(sc.flows, sc.seed).due(run.sim.time))
    assert arrivals >= 99            # 100 /s for 1 s (regular)
    assert run.refused == 40 + arrivals - 50
    # no cap (the core's default): all of them are placed
    free = ScenarioRun(sc)
    free.advance(1.0)
    assert free.sim.state.n == 40 + arrivals


def test_memory_budget_option_and_environment(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv(limits.MEMORY_BUDGET_ENV, raising=False)
    assert cli.main(["check", "default"]) == 0
    capsys.readouterr()
    assert cli.main(["check", "default", "--memory-budget", "100MiB"]) == 2
    err = capsys.readouterr().err.strip()
    assert "memory: expected an estimated peak of at most 100.0 MiB" in err, err
    monkeypatch.setenv(limits.MEMORY_BUDGET_ENV, "200MB")
    assert cli.main(["run", "default", "--headless", "--duration", "1"]) == 2
    assert "at most 190.7 MiB" in capsys.readouterr().err
    assert cli.main(["check", "default", "--memory-budget", "lots"]) == 2
    assert "--memory-budget: expected a size" in capsys.readouterr().err
    assert limits.parse_bytes("4GiB") == 4 * 2**30 and limits.parse_bytes("1e9") == 10**9


def test_estimate_grows_with_every_grid():
    base = scenario_from_dict(_one_flow())
    e0 = limits.estimate_memory(base)
    walled = _one_flow()
    walled["world"]["walls"] = [[[10, 0], [10, 8]]]
    e1 = limits.estimate_memory(scenario_from_dict(walled))
    assert e1["route fields"] == 1 * (100 * 50) * limits.ROUTE_CELL_BYTES + \
        (100 * 50) * limits.ROUTE_BUILD_CELL_BYTES  # 20 x 10 m at 0.2 m, one goal
    trail = {**_one_flow(), "trail": {"enabled": True, "resolution": 0.5}}
    e2 = limits.estimate_memory(scenario_from_dict(trail))
    assert e2["trail grid"] == 40 * 20 * limits.TRAIL_CELL_BYTES
    assert "ROS map topic" in e0 and "ROS map topic" not in limits.estimate_memory(base, ros=False)
    # a walker of the ROS node costs what the node's bound counts (its messages), a
    # headless one what the core's arrays take
    headless = limits.estimate_memory(base, ros=False)["walkers"]
    assert e0["walkers"] * limits.WALKER_BYTES == headless * limits.NODE_WALKER_BYTES > 0


# --------------------------------------------------------------------------- CLI
def test_lattice_duration_is_honoured(capsys):
    import json
    assert cli.main(["run", "nondirected", "--duration", "7", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["steps_done"] == 7      # duration / lattice.step_time (1 s)
    assert cli.main(["run", "nondirected", "--duration", "0.3"]) == 2
    assert "at least one lattice step" in capsys.readouterr().err
    assert cli.main(["run", "nondirected", "--duration", "1e12"]) == 2
    assert "--duration: expected at most 10000000 lattice steps" in capsys.readouterr().err


def test_seed_option_bounded_like_the_file(capsys):
    assert cli.main(["run", "default", "--headless", "--duration", "1",
                     "--seed", str(2**64)]) == 2
    err = capsys.readouterr().err
    assert "--seed: expected an integer in 0 .. 2^62" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("exc", [MemoryError(), ValueError("bad\nsecond line"),
                                 RecursionError("maximum recursion depth exceeded")])
def test_escaped_errors_become_one_line(exc, monkeypatch, capsys):
    import ped_sim_ros.cli.check as check

    def boom(args):
        raise exc
    monkeypatch.setattr(check, "main", boom)
    monkeypatch.delenv("PED_SIM_TRACEBACK", raising=False)
    assert cli.main(["check", "some.yaml"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: some.yaml: ")


@pytest.mark.slow
def test_estimate_is_above_a_measured_peak(tmp_path):
    """The estimate bounds what a run really uses: a 400 x 400 m walled world with 3
    goals (3 route fields of 4e6 cells) and 20,000 walkers, headless, in a child."""
    d = {"world": {"bounds": [0, 0, 400, 400], "walls": [[[200, 0], [200, 300]]]},
         "duration": 0.5, "flows": [
             {"name": f"f{i}", "source": {"rect": [10, 10, 190, 390]},
              "goals": [{"rect": [380 - 10 * i, 380, 385 - 10 * i, 390]}],
              "initial": 20000 if i == 0 else 1} for i in range(3)]}
    est = limits.estimate_memory(scenario_from_dict(d), ros=False)["total"]
    code = ("import resource; from ped_sim_ros.scenario import scenario_from_dict; "
            "from ped_sim_ros.cli.run import run_headless; "
            f"run_headless(scenario_from_dict({d!r}), 0.5, progress=False); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, cwd=ROOT)
    peak = int(out.stdout.strip().splitlines()[-1])
    assert peak <= est, (peak, est)
    # and not absurdly above it: the coefficients are measured, rounded up < 2x, plus
    # the fixed base (300 MiB estimated for ~150-250 MiB measured)
    assert est < 3 * peak, (peak, est)


def test_numbers_in_docs_match_the_code():
    """docs/limits.md: one table row per bound, `NAME` then its value as a number."""
    rows = {}
    for line in (ROOT / "docs" / "limits.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and cells[1].startswith("`") and cells[1].endswith("`"):
            rows[cells[1].strip("`")] = cells[2].split()[0]
    for name in ("MAX_FILE_BYTES", "MAX_YAML_NODES", "MAX_YAML_DEPTH", "MAX_ALIAS_NODES",
                 "MAX_COORD", "MAX_WORLD_AREA", "MAX_SEGMENTS", "MAX_OBSTACLES",
                 "MAX_POLYGON_VERTICES", "MAX_MAP_CELLS", "MAX_WALKERS", "MAX_DENSITY",
                 "MAX_RATE", "MAX_FLOWS", "MAX_DESTINATIONS", "MAX_GOAL_RADIUS", "MAX_STEPS",
                 "SEED_MAX", "MAX_TRAIL_CELLS", "MAX_LATTICE_SITES", "MAX_LATTICE_WALKERS",
                 "MAX_LATTICE_WORK", "DEFAULT_MEMORY_BUDGET"):
        assert name in rows, name
        assert float(rows[name]) == float(getattr(limits, name)), (name, rows[name])


def _bound_rows(text: str, section: str | None = None) -> tuple[list, list]:
    """The rows (input, name, default) of the tables with columns name and default, and
    (input, bound) of the robots' table, in ``text`` (below the heading ``section``,
    up to the next heading of its level, when given)."""
    lines = text.splitlines()
    if section is not None:
        start = lines.index(section)
        level = section.split()[0]
        end = next((i for i in range(start + 1, len(lines))
                    if lines[i].split(" ")[0] in ("#" * n for n in range(1, len(level) + 1))),
                   len(lines))
        lines = lines[start + 1:end]
    rows, robots, head = [], [], None
    for line in lines:
        if not line.startswith("|"):
            head = None
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if head is None:
            head = cells
        elif set("".join(cells)) <= set("- "):
            continue
        elif head[1:3] == ["name", "default"]:
            rows.append(tuple(cells[:3]))
        elif head[:2] in (["input", "bound"], ["robot input", "bound"]):
            robots.append(tuple(cells[:2]))
    return rows, robots


def test_readme_lists_every_bound_of_docs_limits():
    """README's limits section lists every bound of docs/limits.md with its default
    (docs/limits.md adds the reasons), and points there."""
    docs_rows, docs_robots = _bound_rows((ROOT / "docs" / "limits.md").read_text())
    readme = (ROOT / "README.md").read_text()
    rows, robots = _bound_rows(readme, "### Limits")
    assert len(docs_rows) >= 40 and len(docs_robots) >= 20      # the tables were found
    assert rows == docs_rows
    assert robots == docs_robots
    section = readme[readme.index("### Limits"):readme.index("## Trajectories for PedPy")]
    assert "(docs/limits.md)" in section
