"""Scenario files: bundled scenarios load, every kind of mistake gets one clear line."""
from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from ped_sim_ros.core.geometry import Area
from ped_sim_ros.core.maps import OccupancyMap
from ped_sim_ros.core.space import segments_intersect
from ped_sim_ros.scenario.nav2_map import save_nav2_map
from ped_sim_ros.scenario import (
    ScenarioError, bundled, list_bundled, load_scenario, parse_yaml, scenario_from_dict, summary,
)

CONFIG = Path(__file__).resolve().parents[1] / "config"
OURS = ["default", "lanes", "door", "crossing", "map_room"]


# --------------------------------------------------------------------------- bundled
@pytest.mark.parametrize("path", sorted(p for p in CONFIG.glob("*.yaml")
                                         if not p.name.endswith(".params.yaml")),
                         ids=lambda p: p.name)
def test_every_bundled_scenario_loads_and_summarises(path):
    s = load_scenario(path)
    assert s.name and s.duration > 0
    text = summary(s)
    assert s.name in text and f"model {s.model}" in text
    if s.model == "social_force":
        assert s.flows and s.world is not None


def test_our_scenarios_are_bundled_and_found_by_name():
    names = list_bundled()
    for name in OURS:
        assert name in names
        p = Path(bundled(name))
        assert p.is_file() and p.name == f"{name}.yaml"
        assert Path(bundled(f"{name}.yaml")) == p
    assert Path(bundled("maps/room.yaml")).is_file()
    assert load_scenario("lanes").name == "lanes"         # a bare name works too
    with pytest.raises(FileNotFoundError, match="expected a bundled scenario .*lanes"):
        bundled("no_such_scenario")


def test_lanes_is_the_periodic_counterflow_corridor():
    s = load_scenario(bundled("lanes"))
    w = s.world
    assert w.bounds == (0, 0, 50, 10) and w.periodic_x
    assert (s.duration, s.seed, s.social_force.step_time) == (180, 1, 0.8)
    assert [(f.initial, f.direction, f.rate) for f in s.flows] == [
        (75, (1.0, 0.0), 0.0), (75, (-1.0, 0.0), 0.0)]
    # the walls are at y = 0 and y = 10 across the whole length
    assert sorted(w.segments().tolist()) == [[0, 0, 50, 0], [0, 10, 50, 10]]


def test_door_has_one_passage_of_1_m_at_x_10():
    s = load_scenario(bundled("door"))
    segs = s.world.segments()
    ys = np.linspace(0.05, 9.95, 199)
    passable = ~segments_intersect(np.stack([np.full_like(ys, 9.0), ys], 1),
                                   np.stack([np.full_like(ys, 11.0), ys], 1), segs)
    open_ys = ys[passable]
    # straight moves across x = 10 get through only at 4.5 < y < 5.5 (the 1 m door)
    assert open_ys.min() > 4.5 and open_ys.max() < 5.5 and len(open_ys) >= 18
    assert [f.initial for f in s.flows] == [50, 50]
    left, right = s.flows
    assert left.source.bbox[2] < 10 < left.goals[0].bbox[0]     # each wants the other room
    assert right.source.bbox[0] > 10 > right.goals[0].bbox[2]


def test_crossing_is_a_plus_of_4_m_corridors_with_four_inflows():
    s = load_scenario(bundled("crossing"))
    segs = s.world.segments()
    c = np.array([20.0, 20.0])
    # from the centre one can walk straight out along each arm, not diagonally into a
    # corner block
    for end in ([0, 20], [40, 20], [20, 0], [20, 40]):
        assert not segments_intersect(c, end, segs)[0]
    for corner in ([5, 5], [35, 5], [35, 35], [5, 35]):
        assert segments_intersect(c, corner, segs)[0]
    assert sorted(f.rate for f in s.flows) == [0.8] * 4 and s.duration == 300
    for f in s.flows:       # each flow ends at the opposite end of the plus
        d = f.goals[0].center - f.source.center
        assert np.hypot(*d) > 34


def test_default_has_open_ends_a_pillar_and_two_inflows():
    s = load_scenario(bundled("default"))
    assert s.duration == 60 and len(s.world.obstacles) == 1
    assert [f.rate for f in s.flows] == [1.0, 1.0]
    assert all(f.on_arrival == "remove" for f in s.flows)
    pillar = Area.polygon(s.world.obstacles[0])
    assert pillar.contains([[15, 3]])[0]
    # the corridor ends are open: no border segment at x = 0 or x = 30
    segs = s.world.segments()
    assert not np.any((segs[:, 0] == segs[:, 2]) & np.isin(segs[:, 0], [0, 30]))


def test_map_room_takes_walls_and_bounds_from_the_nav2_map():
    s = load_scenario(bundled("map_room"))
    w = s.world
    assert w.map is not None and w.map_file == "maps/room.yaml"
    assert w.bounds == w.map.bounds() == (-0.5, -0.5, 20.5, 10.5)
    # the internal wall blocks, the gap does not
    assert w.blocked([[10, 2], [10, 5], [5, 5]]).tolist() == [True, False, False]
    grid = w.occupancy()
    assert grid.blocked_at([[10, 2]])[0] and not grid.blocked_at([[10, 5]])[0]
    assert "420 x 220 cells at 0.05 m" in summary(s)


def test_trail_and_lattice_scenarios_are_accepted():
    s = scenario_from_dict({
        "name": "triangle", "duration": 600, "model": "social_force",
        "world": {"bounds": [0, 0, 40, 40]},
        "trail": {"enabled": True, "q": 5, "T": 200},
        "flows": [{"source": {"circle": [5, 5, 1]},
                   "goals": [{"circle": [35, 5, 1]}, {"circle": [20, 31, 1]}],
                   "on_arrival": "loop", "initial": 10}]})
    assert s.trail.enabled and s.trail.q == 5 and s.trail.T == 200
    assert s.flows[0].on_arrival == "loop" and len(s.flows[0].goals) == 2
    lat = scenario_from_dict({"model": "active_walker", "seed": 3,
                              "lattice": {"size": [100, 100], "n_walkers": 100}})
    assert lat.world is None and lat.flows == [] and lat.lattice["n_walkers"] == 100
    # the lattice section is checked as the run reads it (core.lattice_params.LatticeParams)
    with pytest.raises(ScenarioError, match="lattice: unknown parameter"):
        scenario_from_dict({"model": "active_walker", "lattice": {"anything": 1}})


def test_scenario_from_dict_defaults_and_map_base_dir(tmp_path):
    grid = np.zeros((40, 60), np.int8)
    grid[:, 30] = 100                              # a wall at x = 3.0 .. 3.1
    save_nav2_map(OccupancyMap(grid, 0.1), tmp_path / "m.yaml")
    s = scenario_from_dict({"world": {"map": "m.yaml"},
                            "flows": [{"source": {"rect": [0.5, 0.5, 2, 3]},
                                       "goals": [{"point": [5, 2]}], "rate": 1}]},
                           base_dir=tmp_path)
    assert s.path is None and s.name == "scenario" and s.seed == 0 and s.duration == 60
    f = s.flows[0]
    assert (f.on_arrival, f.process, f.initial, f.start, f.stop, f.goal_radius) == (
        "remove", "poisson", 0, 0.0, None, 0.5)
    assert s.world.bounds == (0.0, 0.0, 6.0, 4.0)
    assert f.expected_count(60) == 60


# --------------------------------------------------------------------------- errors
GOOD = """\
name: t
duration: 10
world:
  bounds: [0, 0, 20, 10]
  walls: [[[0, 0], [20, 0]], [[0, 10], [20, 10]]]
  obstacles: [[[9, 4], [11, 4], [11, 6], [9, 6]]]
flows:
  - name: a
    source: {rect: [1, 1, 3, 9]}
    goals: [{rect: [17, 1, 19, 9]}]
    initial: 5
  - name: b
    source: {rect: [17, 1, 19, 9]}
    goals: [{rect: [1, 1, 3, 9]}]
    rate: 0.5
"""


def message(tmp_path, text, name="bad.yaml") -> str:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    msg = str(e.value)
    assert "\n" not in msg, msg                     # one line
    assert msg.startswith(f"{p}: "), msg            # names the file
    return msg[len(str(p)) + 2:]


def test_the_good_base_file_loads(tmp_path):
    (tmp_path / "good.yaml").write_text(GOOD)
    s = load_scenario(tmp_path / "good.yaml")
    assert [f.name for f in s.flows] == ["a", "b"]


def edited(old, new):
    assert old in GOOD, old
    return GOOD.replace(old, new, 1)


@pytest.mark.parametrize("text, expected", [
    # the example of the task
    (edited("rate: 0.5", "rate: -2"), "flows[1].rate: expected a number >= 0 and <= 100, got -2"),
    # unknown keys, with the allowed ones and a suggestion
    (GOOD + "flow: []\n", "flow: expected one of the keys name, description, seed, duration, "
     "model, world, social_force, trail, lattice, flows, robots, ros, metrics, got unknown key "
     "'flow' (did you mean 'flows'?)"),
    (edited("initial: 5", "initial: 5\n    rat: 1"), "flows[0].rat: expected one of the keys "
     "name, source, goals, direction, on_arrival, initial, rate, process, start, stop, "
     "speed, goal_radius, got unknown key 'rat' (did you mean 'rate'?)"),
    (edited("bounds:", "periodic: true\n  bounds:"), "world.periodic: expected one of the "
     "keys bounds, periodic_x, walls, obstacles, map, got unknown key 'periodic' "
     "(did you mean 'periodic_x'?)"),
    (GOOD + "social_force: {taus: 1}\n", "social_force.taus: expected one of the keys tau,"),
    # wrong types
    (edited("duration: 10", "duration: long"), "duration: expected a number > 0, got a "
     "string 'long'"),
    (edited("initial: 5", "initial: 2.5"), "flows[0].initial: expected an integer >= 0 and <= "
     "200000, got a number 2.5"),
    (edited("name: t", "name: [t]"), "name: expected a string, got a list ['t']"),
    (GOOD + "trail: {enabled: maybe}\n", "trail.enabled: expected true or false, got a "
     "string 'maybe'"),
    (edited("flows:\n", "flows:\n  - 3\n"), "flows[0]: expected a mapping of keys, got an "
     "integer 3"),
    (GOOD + "ros: [1]\n", "ros: expected a mapping of keys, got a list [1]"),
    # NaN / inf / negative
    (edited("duration: 10", "duration: .nan"), "duration: expected a finite number > 0, got "
     ".nan"),
    (edited("rate: 0.5", "rate: .inf"), "flows[1].rate: expected a finite number >= 0 and <= "
     "100, got .inf"),
    (edited("initial: 5", "initial: -3"), "flows[0].initial: expected an integer >= 0 and <= "
     "200000, got -3"),
    (edited("name: t", "name: t\nseed: -1"), "seed: expected an integer >= 0 and <= "
     "4611686018427387904, got -1"),
    (edited("rate: 0.5", "rate: 0.5\n    goal_radius: -1"), "flows[1].goal_radius: expected a "
     "number >= 0 and <= 100, got -1"),
    (edited("rate: 0.5", "rate: 0.5\n    start: 5\n    stop: 2"), "flows[1].stop: expected a "
     "number >= 5 and <= 500000, got 2"),
    # parameter values through core.params, with the field path
    (GOOD + "social_force: {tau: 0.001}\n", "social_force.tau: expected >= 0.01, got 0.001"),
    (GOOD + "social_force: {sigma: .nan}\n", "social_force.sigma: expected a finite number, "
     "got nan"),
    (GOOD + "social_force: {speed_min: 2, speed_max: 1}\n", "social_force.speed_min: expected "
     "<= speed_max (1.0), got 2.0"),
    (GOOD + "trail: {T: 0}\n", "trail.T: expected > 0.0, got 0"),
    # missing required keys and empty flows
    (GOOD.split("world:")[0] + "flows:" + GOOD.split("flows:")[1],
     "world: expected a value (required for model social_force), got nothing"),
    (GOOD.split("flows:")[0], "flows: expected a list of at least one flow (required for "
     "model social_force), got nothing"),
    (GOOD.split("flows:")[0] + "flows: []\n", "flows: expected a list of at least one flow, "
     "got an empty list"),
    (edited("    source: {rect: [1, 1, 3, 9]}\n", ""), "flows[0].source: expected a value "
     "(required), got nothing"),
    (edited("  bounds: [0, 0, 20, 10]\n", ""), "world.bounds: expected [xmin, ymin, xmax, "
     "ymax] (required unless world.map gives the extent), got nothing"),
    (edited("    goals: [{rect: [17, 1, 19, 9]}]\n", ""), "flows[0]: expected exactly one of "
     "goals (a list of areas) or direction [dx, dy], got neither"),
    (edited("    initial: 5", "    initial: 5\n    direction: [1, 0]"), "flows[0]: expected "
     "exactly one of goals (a list of areas) or direction [dx, dy], got both"),
    (edited("    initial: 5", "    initial: 0"), "flows[0]: expected initial > 0 or rate > 0 "
     "(a flow that brings walkers), got initial 0 and rate 0"),
    # sources and goals in walls, obstacles, outside the world, equal
    (edited("source: {rect: [1, 1, 3, 9]}", "source: {rect: [9.5, 4.5, 10.5, 5.5]}"),
     "flows[0].source: expected an area with walkable space, got {rect: [9.5, 4.5, 10.5, "
     "5.5]} inside world.obstacles[0]"),
    (edited("goals: [{rect: [17, 1, 19, 9]}]", "goals: [{point: [10, 5]}]"),
     "flows[0].goals[0]: expected an area with walkable space, got {point: [10.0, 5.0]} "
     "inside world.obstacles[0]"),
    (edited("goals: [{rect: [17, 1, 19, 9]}]", "goals: [{point: [5, 10]}]"),
     "flows[0].goals[0]: expected a point off the walls, got {point: [5.0, 10.0]} on "
     "world.walls[1]"),
    (edited("source: {rect: [1, 1, 3, 9]}", "source: {rect: [-2, 1, 3, 9]}"),
     "flows[0].source: expected an area inside the world bounds [0.0, 0.0, 20.0, 10.0], got "
     "{rect: [-2.0, 1.0, 3.0, 9.0]} reaching [-2.0, 1.0, 3.0, 9.0]"),
    (edited("goals: [{rect: [1, 1, 3, 9]}]", "goals: [{circle: [19, 5, 2]}]"),
     "flows[1].goals[0]: expected an area inside the world bounds [0.0, 0.0, 20.0, 10.0], got "
     "{circle: [19.0, 5.0, 2.0]} reaching [17.0, 3.0, 21.0, 7.0]"),
    (edited("goals: [{rect: [17, 1, 19, 9]}]", "goals: [{rect: [1, 1, 3, 9]}]"),
     "flows[0].goals[0]: expected a goal different from the source, got the same area "
     "{rect: [1.0, 1.0, 3.0, 9.0]}"),
    # geometry and areas
    (edited("source: {rect: [1, 1, 3, 9]}", "source: {rect: [3, 1, 1, 9]}"),
     "flows[0].source.rect: expected [x0, y0, x1, y1] with x0 < x1 and y0 < y1, got [3.0, "
     "1.0, 1.0, 9.0]"),
    (edited("source: {rect: [1, 1, 3, 9]}", "source: {square: [1, 1, 3, 9]}"),
     "flows[0].source: expected an area: one of {rect: [x0, y0, x1, y1]}, {circle: [x, y, "
     "r]}, {point: [x, y]}, {polygon: [[x, y], ...]}, got unknown kind 'square'"),
    (edited("goals: [{rect: [17, 1, 19, 9]}]", "goals: {rect: [17, 1, 19, 9]}"),
     "flows[0].goals: expected a list of areas, e.g. [{rect: [...]}], got a single mapping "
     "{rect: [17, 1, 19, 9]} (put it in [ ])"),
    (edited("[[9, 4], [11, 4], [11, 6], [9, 6]]", "[[9, 4], [11, 6], [11, 4], [9, 6]]"),
     "world.obstacles[0]: expected a simple polygon (edges must not cross), got edges 0 and "
     "2 crossing"),
    (edited("[[0, 0], [20, 0]], [[0, 10]", "[[0, 0]], [[0, 10]"),
     "world.walls[0]: expected a polyline of at least 2 points [[x, y], ...], got 1 point "
     "[[0, 0]]"),
    (edited("[[0, 0], [20, 0]], [[0, 10]", "[[0, 0], [20, .nan]], [[0, 10]"),
     "world.walls[0][1]: expected finite 2 numbers [x, y], got [20, .nan]"),
    (edited("bounds: [0, 0, 20, 10]", "bounds: [0, 0, 20]"),
     "world.bounds: expected 4 numbers [xmin, ymin, xmax, ymax], got 3 values [0, 0, 20]"),
    (edited("bounds: [0, 0, 20, 10]", "bounds: [20, 0, 0, 10]"),
     "world.bounds: expected [xmin, ymin, xmax, ymax] with xmin < xmax and ymin < ymax, got "
     "[20, 0, 0, 10]"),
    (edited("initial: 5", "initial: 5\n    direction: [0, 0]").replace(
        "    goals: [{rect: [17, 1, 19, 9]}]\n", "", 1),
     "flows[0].direction: expected a non-zero vector [dx, dy], got [0, 0]"),
    # choices, names, speeds
    (edited("initial: 5", "initial: 5\n    on_arrival: vanish"), "flows[0].on_arrival: "
     "expected one of remove, next, loop, got 'vanish'"),
    (edited("name: t", "name: t\nmodel: helbing"), "model: expected one of social_force, "
     "active_walker, got 'helbing'"),
    (edited("name: b", "name: a"), "flows[1].name: expected a unique flow name, got 'a' again "
     "(also flows[0])"),
    (edited("initial: 5", "initial: 5\n    speed: {mean: 1.3, min: 2, max: 1}"),
     "flows[0].speed.min: expected speed min <= max (2 > 1), got min 2, max 1"),
    (edited("initial: 5", "initial: 5\n    speed: {average: 1.3}"), "flows[0].speed.average: "
     "expected one of the keys mean, std, min, max, got unknown key 'average'"),
    # YAML itself
    (GOOD.replace("flows:\n  - name: a", "flows:\n  - name: [a"),
     "line 9, column 11: expected valid YAML, got a syntax error: expected ',' or ']'"),
    (GOOD + "duration: 20\n", "line 16: expected each key once per mapping, got 'duration' "
     "again (first on line 2)"),
    ("- 1\n- 2\n", "(top level): expected a mapping of keys, got a list [1, 2]"),
    ("# nothing\n", "(top level): expected a mapping of scenario keys (name, description, "
     "seed, duration, model, world, social_force, trail, lattice, flows, robots, ros, metrics), got "
     "an empty document"),
])
def test_each_mistake_gives_one_line_with_field_path_and_expectation(tmp_path, text,
                                                                     expected):
    got = message(tmp_path, text)
    assert got.startswith(expected), f"\n got: {got}\nwant: {expected}"


def test_map_errors_name_the_map_file(tmp_path):
    missing = edited("bounds: [0, 0, 20, 10]", "map: maps/nope.yaml")
    got = message(tmp_path, missing)
    assert got.startswith("world.map: expected an existing Nav2 map YAML file (relative to "
                          "the scenario file), got 'maps/nope.yaml' (no such file ")
    assert str(tmp_path / "maps" / "nope.yaml") in got
    # a malformed map: negative resolution
    (tmp_path / "maps").mkdir()
    save_nav2_map(OccupancyMap(np.zeros((100, 200), np.int8), 0.1), tmp_path / "maps" / "m.yaml")
    y = (tmp_path / "maps" / "m.yaml")
    y.write_text(y.read_text().replace("resolution: 0.1", "resolution: -0.1"))
    got = message(tmp_path, edited("bounds: [0, 0, 20, 10]", "map: maps/m.yaml"))
    assert got == (f"world.map: map file {y}: resolution: expected a number > 0.0, got -0.1")
    # a map whose image is not an image
    y.write_text(y.read_text().replace("resolution: -0.1", "resolution: 0.1"))
    (tmp_path / "maps" / "m.pgm").write_bytes(b"garbage")
    got = message(tmp_path, edited("bounds: [0, 0, 20, 10]", "map: maps/m.yaml"))
    assert got.startswith(f"world.map: map file {y}: image: expected a readable map image "
                          "(m.pgm), got")


def test_sources_and_goals_on_occupied_map_cells_are_refused(tmp_path):
    grid = np.zeros((100, 200), np.int8)          # 20 x 10 m at 0.1 m
    grid[:, 150:] = 100                            # x >= 15 occupied
    grid[:, :5] = -1                               # x < 0.5 unknown
    save_nav2_map(OccupancyMap(grid, 0.1), tmp_path / "room.yaml")
    base = edited("bounds: [0, 0, 20, 10]", "bounds: [0, 0, 20, 10]\n  map: room.yaml")
    got = message(tmp_path, base)       # flow a's goal [17, 19] lies in the occupied part
    assert got == ("flows[0].goals[0]: expected an area with walkable space, got {rect: "
                   "[17.0, 1.0, 19.0, 9.0]} on occupied or unknown cells of the map room.yaml")
    got = message(tmp_path, base.replace("{rect: [1, 1, 3, 9]}", "{point: [0.2, 5]}"))
    assert got.startswith("flows[0].source: expected an area with walkable space, got {point:"
                          " [0.2, 5.0]} on occupied or unknown cells of the map room.yaml")
    # partly blocked is fine: the spawner rejects blocked samples
    ok = base.replace("[17, 1, 19, 9]", "[13, 1, 16, 9]")
    (tmp_path / "ok.yaml").write_text(ok)
    s = load_scenario(tmp_path / "ok.yaml")
    assert s.world.blocked([[15.5, 5], [14, 5], [0.2, 5]]).tolist() == [True, False, True]


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(ScenarioError) as e:
        load_scenario(tmp_path / "nope.yaml")
    assert str(e.value).startswith(f"{tmp_path / 'nope.yaml'}: expected an existing scenario "
                                   "file (or a bundled name: ")
    (tmp_path / "bin.yaml").write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(ScenarioError, match="expected a readable UTF-8 text file"):
        load_scenario(tmp_path / "bin.yaml")


def test_scenario_from_dict_errors_use_the_given_source():
    with pytest.raises(ScenarioError) as e:
        scenario_from_dict({"world": {"bounds": [0, 0, 1, 1]}, "flows": [{"source": 5}]},
                           source="/ped_sim/scenario")
    assert str(e.value) == ("/ped_sim/scenario: flows[0].source: expected an area: one of "
                            "{rect: [x0, y0, x1, y1]}, {circle: [x, y, r]}, {point: [x, y]}, "
                            "{polygon: [[x, y], ...]}, got an integer 5")


def test_summary_reports_world_flows_and_changed_parameters(tmp_path):
    text = GOOD + "social_force: {tau: 0.7}\nros: {publish_rate: 10}\n"
    (tmp_path / "s.yaml").write_text(text)
    out = summary(load_scenario(tmp_path / "s.yaml"))
    for part in ["scenario 't'", "world 20 x 10 m", "2 wall polyline(s), 1 obstacle(s), "
                 "6 border segment(s)", "flows (2):", "initial 5, no inflow; ~5 walkers",
                 "0.5/s poisson from 0 s to the end; ~5 walkers", "walkers over the run: ~10",
                 "social_force: tau 0.7 (default 0.5)", "trail: defaults",
                 "ros: {publish_rate: 10}"]:
        assert part in out, part


def test_world_segments_objects_and_blocked():
    s = scenario_from_dict({"world": {"bounds": [0, 0, 10, 10],
                                      "walls": [[[0, 0], [10, 0], [10, 10]]],
                                      "obstacles": [[[4, 4], [6, 4], [5, 6]]]},
                            "flows": [{"source": {"point": [1, 1]},
                                       "goals": [{"point": [9, 9]}], "initial": 1}]})
    segs, obj = s.world.segments_with_objects()
    assert segs.shape == (5, 4) and obj.tolist() == [0, 0, 1, 1, 1]
    b = s.world.blocked([[5, 4.5], [1, 1], [11, 5], [5, 0.05]], clearance=0.1)
    assert b.tolist() == [True, False, True, True]


def test_exponent_floats_without_a_dot_are_numbers():
    """PyYAML reads ``1e-3`` as a string (YAML 1.1); users write it as a number."""
    data = parse_yaml("name: e\nduration: 1e1\nworld: {bounds: [0, 0, 10, 10]}\n"
                      "social_force: {noise: 5e-2}\n"
                      "flows:\n  - name: a\n    source: {rect: [1, 1, 2, 2]}\n"
                      "    goals: [{rect: [8, 8, 9, 9]}]\n    rate: 1e-1\n", "<t>")
    sc = scenario_from_dict(data)
    assert sc.duration == 10.0 and sc.social_force.noise == 0.05
    assert sc.flows[0].rate == 0.1


def test_social_force_preset_and_overrides():
    base = {"name": "p", "duration": 5, "world": {"bounds": [0, 0, 10, 10]},
            "flows": [{"name": "a", "source": {"rect": [1, 1, 2, 2]},
                       "goals": [{"rect": [8, 8, 9, 9]}], "rate": 1}]}
    sc = scenario_from_dict({**base, "social_force": {"preset": "calibrated", "tau": 0.6}})
    p = sc.social_force
    assert (p.step_time, p.V0, p.c, p.R, p.tau) == (0.8, 2.5, 0.3, 0.1, 0.6)
    with pytest.raises(ScenarioError, match=r"social_force.preset: expected one of"):
        scenario_from_dict({**base, "social_force": {"preset": "fastest"}})


def test_check_says_which_trail_model_departs_from_the_paper():
    """``ped-sim check`` (the summary) names what a trail scenario takes from beyond
    [HMS94]: the direction coupling of [HKM97] and our ``sideways: true``; the bundled
    force-coupled way systems are the paper's model."""
    text = summary(load_scenario(bundled("triangle_direction")))
    assert "2 departure(s) from [HMS94]" in text
    assert "sideways: true: ours, not in [HKM97]" in text
    assert "trail model: the paper's" in summary(load_scenario(bundled("triangle")))
    hkm = scenario_from_dict({"world": {"bounds": [0, 0, 20, 10]},
                              "trail": {"enabled": True, "q": 0.01, "coupling": "direction",
                                        "attractiveness": 10.0, "sideways": False},
                              "flows": [{"source": {"rect": [1, 1, 2, 2]},
                                         "direction": [1, 0], "initial": 1}]})
    text = summary(hkm)
    assert "1 departure(s) from [HMS94]" in text and "sideways" not in text.split(
        "trail model:")[1]
