"""Writes the hostile scenario corpus of test/test_hostile.py into this directory.

    python test/hostile/make_corpus.py

Every file here is a scenario that ``ped-sim check`` and ``ped-sim run`` must refuse
with one line (exit status 2, no traceback). ``EXPECT`` maps each file to a piece of
text its error line must contain (the field or the bound). The files are committed;
this script documents how they were made and rewrites them identically (seeded).
Files that would be large (a 16,000 x 16,000 map, a 5 MB scenario) or cannot be
committed (a directory, a missing file) are made by the test itself.
"""
from __future__ import annotations

import random
from pathlib import Path

HERE = Path(__file__).resolve().parent

WORLD = "world: {bounds: [0, 0, 20, 10]}\n"
FLOW = "  - {name: a, source: {rect: [1, 1, 3, 9]}, goals: [{rect: [17, 1, 19, 9]}], initial: 10}\n"
OK = WORLD + "flows:\n" + FLOW


def flow(**kw) -> str:
    """One flow line with fields replaced (values are YAML text)."""
    f = {"name": "a", "source": "{rect: [1, 1, 3, 9]}", "goals": "[{rect: [17, 1, 19, 9]}]",
         "initial": "10"}
    f.update(kw)
    f = {k: v for k, v in f.items() if v is not None}
    return "  - {" + ", ".join(f"{k}: {v}" for k, v in f.items()) + "}\n"


def with_flow(**kw) -> str:
    return WORLD + "flows:\n" + flow(**kw)


def laughs(levels: int = 12, refs: int = 10, indent: str = "  ") -> str:
    """The "billion laughs": each level lists the previous one ``refs`` times."""
    lines = [f'{indent}l0: &l0 "lol"\n']
    for i in range(1, levels + 1):
        lines.append(f"{indent}l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * refs) + "]\n")
    return "".join(lines)


def bomb(levels: int = 12) -> str:
    return OK + "metrics:\n  defs:\n" + laughs(levels, indent="    ") + f"  bomb: *l{levels}\n"


def nested(depth: int) -> str:
    return OK + "metrics:\n  deep: " + "[" * depth + "1" + "]" * depth + "\n"


def nested_map(depth: int) -> str:
    return OK + "metrics:\n  deep: " + "{a: " * depth + "1" + "}" * depth + "\n"


def polygon(k: int, cx=10.0, cy=5.0, r=3.0) -> str:
    import math
    pts = [(cx + r * math.cos(2 * math.pi * i / k), cy + r * math.sin(2 * math.pi * i / k))
           for i in range(k)]
    return "[" + ", ".join(f"[{x:.4f}, {y:.4f}]" for x, y in pts) + "]"


CORPUS: dict[str, tuple[str | bytes, str]] = {}


def add(name: str, text, expect: str) -> None:
    assert name not in CORPUS, name
    CORPUS[name] = (text, expect)


# ------------------------------------------------------------------ YAML itself
add("alias_bomb.yaml", bomb(), "aliases")
add("alias_bomb_flows.yaml", "metrics:\n" + laughs() + WORLD + "flows: *l12\n", "aliases")
add("alias_bomb_bounds.yaml",
    "l0: &l0 [0, 0, 20, 10]\n" + "".join(
        f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]\n" for i in range(1, 13))
    + "world: {bounds: *l12}\nflows:\n" + FLOW, "aliases")
add("alias_wide.yaml", OK + "metrics:\n  base: &b [" + ", ".join(["1"] * 200) + "]\n  many: ["
    + ", ".join(["*b"] * 100) + "]\n", "aliases")
add("alias_recursive.yaml", OK + "metrics:\n  loop: &a [1, *a]\n", "recursive")
add("alias_merge_bomb.yaml", OK + "metrics:\n  m0: &m0 {a: 1, b: 2, c: 3, d: 4, e: 5}\n" + "".join(
    f"  m{i}: &m{i} {{<<: [" + ", ".join([f"*m{i - 1}"] * 10) + f"], k{i}: {i}}}\n" for i in range(1, 8)),
    "aliases")
add("alias_undefined.yaml", OK + "metrics: {x: *nothere}\n", "undefined alias")
add("nesting_2000_lists.yaml", nested(2000), "nested at most")
add("nesting_2000_maps.yaml", nested_map(2000), "nested at most")
add("nesting_40.yaml", nested(40), "nested at most")
add("duplicate_keys.yaml", OK + "seed: 1\nseed: 2\n", "once per mapping")
add("duplicate_flow_keys.yaml", WORLD + "flows:\n  - name: a\n    name: b\n    source: {rect: [1, 1, 3, 9]}\n"
    "    goals: [{rect: [17, 1, 19, 9]}]\n    initial: 1\n", "once per mapping")
add("tabs.yaml", "world:\n\tbounds: [0, 0, 20, 10]\nflows:\n" + FLOW, "YAML")
add("empty.yaml", "", "empty document")
add("only_comment.yaml", "# nothing here\n", "empty document")
_rng = random.Random(12)
add("binary_garbage.yaml", bytes(_rng.getrandbits(8) for _ in range(4096)), "UTF-8")
add("non_utf8.yaml", "name: caf\xe9\n".encode("latin-1") + OK.encode(), "UTF-8")
add("utf16.yaml", OK.encode("utf-16"), "UTF-8")
add("nul_bytes.yaml", OK + "name: a\x00b\n", "YAML")
add("control_chars.yaml", OK + "description: \x07\x1b[2J\n", "YAML")
add("top_level_list.yaml", "- 1\n- 2\n", "mapping")
add("top_level_scalar.yaml", "42\n", "mapping")
add("multi_document.yaml", OK + "---\n" + OK, "YAML")
add("python_tag.yaml", OK + "metrics: !!python/object/apply:os.system ['echo owned']\n", "YAML")
add("unclosed_bracket.yaml", "world: {bounds: [0, 0, 20, 10\n", "YAML")
add("int_5000_digits.yaml", OK + "seed: " + "9" * 5000 + "\n", "digits")

# ------------------------------------------------------------------ top level
add("seed_2_64.yaml", OK + "seed: 18446744073709551616\n", "seed")
add("seed_negative.yaml", OK + "seed: -1\n", "seed")
add("seed_float.yaml", OK + "seed: 1.5\n", "seed")
add("seed_string.yaml", OK + "seed: lucky\n", "seed")
add("duration_1e300.yaml", OK + "duration: 1e300\n", "duration")
add("duration_1e9.yaml", OK + "duration: 1e9\n", "duration")
add("duration_nan.yaml", OK + "duration: .nan\n", "duration")
add("duration_inf.yaml", OK + "duration: .inf\n", "duration")
add("duration_zero.yaml", OK + "duration: 0\n", "duration")
add("duration_negative.yaml", OK + "duration: -5\n", "duration")
add("dt_tiny_long.yaml", OK + "duration: 100000\nsocial_force: {dt: 0.001}\n", "duration")
add("model_unknown.yaml", OK + "model: teleport\n", "model")
add("name_list.yaml", OK + "name: [a, b]\n", "name")
add("unknown_key.yaml", OK + "wrold: {}\n", "wrold")
add("social_force_nan.yaml", OK + "social_force: {tau: .nan}\n", "social_force.tau")
add("social_force_string.yaml", OK + "social_force: {V0: strong}\n", "social_force.V0")
add("social_force_unknown.yaml", OK + "social_force: {warp: 9}\n", "social_force")
add("social_force_dt_zero.yaml", OK + "social_force: {dt: 0}\n", "social_force.dt")

# ------------------------------------------------------------------ world
def world(bounds: str, extra: str = "") -> str:
    return f"world: {{bounds: {bounds}{extra}}}\nflows:\n" + FLOW


add("world_missing.yaml", "flows:\n" + FLOW, "world")
add("world_string.yaml", "world: big\nflows:\n" + FLOW, "world")
add("bounds_1e9.yaml", world("[0, 0, 1e9, 1e9]"), "world.bounds")
add("bounds_1e300.yaml", world("[0, 0, 1e300, 1e300]"), "world.bounds")
add("bounds_nan.yaml", world("[0, 0, .nan, 10]"), "world.bounds")
add("bounds_inf.yaml", world("[0, 0, .inf, 10]"), "world.bounds")
add("bounds_neg_inf.yaml", world("[-.inf, 0, 20, 10]"), "world.bounds")
add("bounds_far_away.yaml", "world: {bounds: [1e12, 0, 1000000000020, 10]}\nflows:\n"
    + flow(source="{rect: [1000000000001, 1, 1000000000003, 9]}",
           goals="[{rect: [1000000000017, 1, 1000000000019, 9]}]"), "world.bounds")
add("bounds_reversed.yaml", world("[20, 10, 0, 0]"), "world.bounds")
add("bounds_zero_width.yaml", world("[0, 0, 0, 10]"), "world.bounds")
add("bounds_three.yaml", world("[0, 0, 20]"), "world.bounds")
add("bounds_strings.yaml", world("[a, b, c, d]"), "world.bounds")
add("bounds_bool.yaml", world("[true, 0, 20, 10]"), "world.bounds")
add("walls_nan.yaml", world("[0, 0, 20, 10]", ", walls: [[[0, 0], [.nan, 0]]]"), "world.walls[0]")
add("walls_1e300.yaml", world("[0, 0, 20, 10]", ", walls: [[[0, 0], [1e300, 0]]]"), "world.walls[0]")
add("walls_not_list.yaml", world("[0, 0, 20, 10]", ", walls: 5"), "world.walls")
add("walls_one_point.yaml", world("[0, 0, 20, 10]", ", walls: [[[0, 0]]]"), "world.walls[0]")
add("walls_30002_segments.yaml", world("[0, 0, 20, 10]", ", walls: ["
    + ",".join("[" + ",".join(f"[{i % 2},{(i // 2) % 2}]" for i in range(15_002)) + "]"
               for _ in range(2)) + "]"), "wall and obstacle segments in total")
add("yaml_nodes_100001.yaml", OK + "metrics: [" + ",".join(["0"] * 100_001) + "]\n", "YAML nodes")
add("obstacle_300_vertices.yaml", world("[0, 0, 20, 10]", ", obstacles: [" + polygon(300) + "]"),
    "world.obstacles[0]")
add("obstacles_1001.yaml", world("[0, 0, 20, 10]", ", obstacles: ["
    + ", ".join("[[5, 5], [5.01, 5], [5, 5.01]]" for _ in range(1001)) + "]"), "world.obstacles")
add("obstacle_bowtie.yaml", world("[0, 0, 20, 10]", ", obstacles: [[[8, 4], [12, 6], [12, 4], [8, 6]]]"),
    "world.obstacles[0]")
add("obstacle_1e300.yaml", world("[0, 0, 20, 10]", ", obstacles: [[[1e300, 0], [0, 1e300], [0, 0]]]"),
    "world.obstacles[0]")

# ------------------------------------------------------------------ maps
def map_scenario(map_yaml: str) -> str:
    return f"world: {{map: {map_yaml}}}\nflows:\n" + flow(source="{rect: [0.5, 0.5, 1, 1]}",
                                                          goals="[{rect: [1.5, 1.5, 1.9, 1.9]}]",
                                                          initial="1")


MAPYAML = ("image: {img}\nresolution: {res}\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
           "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
add("map_missing.yaml", map_scenario("maps/nope.yaml"), "world.map")
add("maps/header_16000.pgm", b"P5\n16000 16000\n255\n", "")
add("maps/header_16000.yaml", MAPYAML.format(img="header_16000.pgm", res=0.05), "")
add("map_header_16000.yaml", map_scenario("maps/header_16000.yaml"), "cells")
add("maps/ihdr_20000.png", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + (20000).to_bytes(4, "big")
    + (20000).to_bytes(4, "big") + b"\x08\x00\x00\x00\x00" + b"\x00" * 4, "")
add("maps/ihdr_20000.yaml", MAPYAML.format(img="ihdr_20000.png", res=0.05), "")
add("map_png_20000.yaml", map_scenario("maps/ihdr_20000.yaml"), "cells")
add("maps/small.pgm", b"P5\n4 4\n255\n" + bytes([254] * 16), "")
add("maps/tiny_resolution.yaml", MAPYAML.format(img="small.pgm", res="1.0e-9"), "")
add("map_tiny_resolution.yaml", map_scenario("maps/tiny_resolution.yaml"), "resolution")
add("maps/huge_extent.yaml", MAPYAML.format(img="small.pgm", res=10000.0), "")
add("map_huge_extent.yaml", "world: {map: maps/huge_extent.yaml}\nflows:\n"
    + flow(source="{rect: [100, 100, 200, 200]}", goals="[{rect: [3000, 3000, 3100, 3100]}]",
           initial="1"), "world.map")
add("maps/bomb.yaml", "l0: &l0 [1]\n" + "".join(
    f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]\n" for i in range(1, 13))
    + MAPYAML.format(img="small.pgm", res=0.5), "")
add("map_yaml_bomb.yaml", map_scenario("maps/bomb.yaml"), "aliases")
add("maps/garbage.pgm", b"P5\nxx yy\n" + bytes(range(256)), "")
add("maps/garbage.yaml", MAPYAML.format(img="garbage.pgm", res=0.5), "")
add("map_garbage_image.yaml", map_scenario("maps/garbage.yaml"), "world.map")
add("maps/nan_origin.yaml", MAPYAML.format(img="small.pgm", res=0.5).replace(
    "[0.0, 0.0, 0.0]", "[.nan, 0.0, 0.0]"), "")
add("map_nan_origin.yaml", map_scenario("maps/nan_origin.yaml"), "world.map")
add("map_is_directory.yaml", map_scenario("maps"), "world.map")

# ------------------------------------------------------------------ flows
add("initial_1e9.yaml", with_flow(initial="1e9"), "flows[0].initial")
add("initial_5e6_200m2.yaml", "world: {bounds: [0, 0, 20, 10]}\nflows:\n"
    + flow(source="{rect: [0, 0, 20, 10]}", goals="[{rect: [18, 4, 20, 6]}]", initial="5e6"),
    "flows[0].initial")
add("initial_density_7.yaml", with_flow(initial="113"), "per m^2")
add("initial_point_100.yaml", with_flow(source="{point: [2, 5]}", initial="100"), "flows[0].initial")
add("initial_total_over_max.yaml", "world: {bounds: [0, 0, 400, 400]}\nflows:\n"
    + flow(name="a", source="{rect: [0, 0, 200, 200]}", goals="[{rect: [390, 390, 400, 400]}]",
           initial="150000")
    + flow(name="b", source="{rect: [200, 200, 400, 400]}", goals="[{rect: [0, 0, 10, 10]}]",
           initial="150000"), "initial walkers in total")
add("initial_negative.yaml", with_flow(initial="-3"), "flows[0].initial")
add("initial_fraction.yaml", with_flow(initial="2.5"), "flows[0].initial")
add("initial_string.yaml", with_flow(initial="many"), "flows[0].initial")
add("initial_nan.yaml", with_flow(initial=".nan"), "flows[0].initial")
add("rate_1e9.yaml", with_flow(rate="1e9"), "flows[0].rate")
add("rate_negative.yaml", with_flow(rate="-2"), "flows[0].rate")
add("rate_nan.yaml", with_flow(rate=".nan"), "flows[0].rate")
add("rate_inf.yaml", with_flow(rate=".inf"), "flows[0].rate")
add("flow_brings_nobody.yaml", with_flow(initial="0"), "flows[0]")
add("flows_10000.yaml", WORLD + "flows:\n" + "".join(
    "  - {source: {point: [2, 5]}, direction: [1, 0], rate: 0.01}\n" for i in range(10_000)),
    "YAML nodes")
add("flows_1001.yaml", WORLD + "flows:\n" + "".join(
    "  - {source: {point: [2, 5]}, direction: [1, 0], rate: 0.01}\n" for i in range(1001)),
    "flows: expected at most 1000 flows")
add("flows_empty.yaml", WORLD + "flows: []\n", "flows")
add("flows_mapping.yaml", WORLD + "flows: {a: 1}\n", "flows")
add("flows_duplicate_names.yaml", WORLD + "flows:\n" + FLOW + FLOW, "flows[1].name")
add("goals_300.yaml", with_flow(goals="[" + ", ".join(
    f"{{point: [{17 + (i % 20) * 0.1:.1f}, {1 + (i // 20) * 0.5:.1f}]}}" for i in range(300)) + "]"),
    "flows[0].goals")
add("destinations_300.yaml", WORLD + "flows:\n" + "".join(
    flow(name=f"f{i}", goals=f"[{{point: [{17 + (i % 20) * 0.1:.1f}, {1 + (i // 20) * 0.5:.1f}]}}]",
         initial="1") for i in range(300)), "distinct destinations")
add("goal_radius_1e300.yaml", with_flow(goal_radius="1e300"), "goal_radius")
add("goal_radius_nan.yaml", with_flow(goal_radius=".nan"), "goal_radius")
add("start_1e300.yaml", with_flow(rate="1", start="1e300"), "flows[0].start")
add("stop_before_start.yaml", with_flow(rate="1", start="10", stop="5"), "flows[0].stop")
add("speed_nan.yaml", with_flow(speed="{mean: .nan}"), "flows[0].speed.mean")
add("speed_1e9.yaml", with_flow(speed="{max: 1e9}"), "flows[0].speed.max")
add("source_outside.yaml", with_flow(source="{rect: [100, 100, 110, 110]}"), "flows[0].source")
add("source_circle_nan.yaml", with_flow(source="{circle: [2, 5, .nan]}"), "flows[0].source")
add("source_polygon_300.yaml", with_flow(source=polygon(300, 2, 5, 0.9)), "flows[0].source")
add("goals_and_direction.yaml", with_flow(direction="[1, 0]"), "flows[0]")
add("direction_zero.yaml", with_flow(goals=None, direction="[0, 0]"), "flows[0].direction")
add("on_arrival_bogus.yaml", with_flow(on_arrival="explode"), "flows[0].on_arrival")

# ------------------------------------------------------------------ trails
add("trail_resolution_001_km2.yaml", "world: {bounds: [0, 0, 1000, 1000]}\n"
    "trail: {enabled: true, q: 1, resolution: 0.01}\nflows:\n" + FLOW, "trail.resolution")
add("trail_resolution_nan.yaml", OK + "trail: {enabled: true, resolution: .nan}\n", "trail.resolution")
add("trail_T_negative.yaml", OK + "trail: {enabled: true, T: -1}\n", "trail.T")
add("trail_enabled_string.yaml", OK + "trail: {enabled: yes please}\n", "trail.enabled")

# ------------------------------------------------------------------ lattice model
LAT = "model: active_walker\nlattice: {lat}\n"
add("lattice_size_1e5.yaml", LAT.format(lat="{size: [100000, 100000]}"), "lattice.size")
add("lattice_size_1e9.yaml", LAT.format(lat="{size: [1000000000, 1000000000]}"), "lattice.size")
add("lattice_sites_1e8_memory.yaml", LAT.format(lat="{size: [10000, 10000], steps: 1}"), "memory")
add("lattice_walkers_1e9.yaml", LAT.format(lat="{n_walkers: 1000000000}"), "lattice.n_walkers")
add("lattice_walkers_1e5_work.yaml", LAT.format(lat="{n_walkers: 100000, steps: 10000000, "
                                                 "size: [1000, 1000]}"), "lattice.steps")
add("lattice_steps_1e9.yaml", LAT.format(lat="{steps: 1000000000}"), "lattice.steps")
add("lattice_steps_negative.yaml", LAT.format(lat="{steps: -1}"), "lattice.steps")
add("lattice_size_string.yaml", LAT.format(lat="{size: huge}"), "lattice.size")
add("lattice_unknown_key.yaml", LAT.format(lat="{gravity: 9.81}"), "lattice")
add("lattice_seed_2_64.yaml", LAT.format(lat="{seed: 18446744073709551616}"), "lattice.seed")
add("lattice_D_nan.yaml", LAT.format(lat="{D: .nan}"), "lattice.D")
add("lattice_not_mapping.yaml", LAT.format(lat="[1, 2]"), "lattice")

# ------------------------------------------------------------------ memory
add("memory_route_fields.yaml", "world: {bounds: [0, 0, 10000, 10000], walls: [[[5000, 0], [5000, 9000]]]}\n"
    "flows:\n" + "".join(flow(name=f"f{i}", source="{rect: [10, 10, 100, 100]}",
                              goals=f"[{{rect: [{9000 + 50 * i}, 10, {9040 + 50 * i}, 100]}}]", initial="1")
                         for i in range(8)), "memory")
add("memory_ros_map.yaml", "world: {bounds: [0, 0, 5000, 5000], obstacles: [" + polygon(200, 2500, 2500, 100)
    + "]}\nflows:\n" + flow(source="{rect: [10, 10, 100, 100]}", goals="[{rect: [4000, 4000, 4100, 4100]}]"),
    "memory")


def write() -> None:
    (HERE / "maps").mkdir(exist_ok=True)
    for name, (text, _) in CORPUS.items():
        data = text if isinstance(text, bytes) else text.encode("utf-8")
        (HERE / name).write_bytes(data)


#: scenario file -> text its one-line error must contain (companion map files excluded)
EXPECT = {k: v for k, (_, v) in CORPUS.items() if not k.startswith("maps/")}

if __name__ == "__main__":
    write()
    print(f"{len(EXPECT)} scenarios, {len(CORPUS) - len(EXPECT)} map files")
