"""Way-system scenarios (config/triangle.yaml, config/square.yaml) as dicts, validated
scenarios and commented YAML files."""
from __future__ import annotations

import textwrap

import numpy as np

from ped_sim_ros.scenario import scenario_from_dict
from ped_sim_ros.studies.way_systems.geometry import entry_points, reference_length


#: Defaults of the bundled way-system scenarios [P] (docs/trails.md, "Choices"):
#: side 30 m; 0.1 walkers/s per ordered pair; T = 400 s (40 walkers of each pair per
#: durability, so trails are reinforced before they fade); footprint range sigma = 1 m
#: (with the repulsion's 0.3 m trails never reach each other: no way system changes);
#: q (None: ``DEFAULT_Q``) below the collapse; 2500 s ~ 6 T; 0.5 m cells (sigma / 2);
#: stride 4 (stamps 0.27 m apart: field within 0.5 % of stride 1 along a trail).
WAY_DEFAULTS = dict(a=30.0, rate=0.1, q=None, T=400.0, duration=2500.0, seed=1,
                    resolution=0.5, stride=4, step_time=2.0, source_radius=1.0,
                    goal_radius=1.0, goal_area=1.0, margin=6.0, sigma=1.0, cutoff=5.0,
                    coupling="force", attractiveness=0.0, visibility=3.0, saturation=0.0,
                    sideways=False)
#: q of the bundled scenarios [P]: the largest sweep value at which no seed collapsed
#: (docs/trails.md, table): the square (whose diagonals cross in a four-trail junction)
#: collapses from 0.008; the triangle from 0.016 with the force of central differences,
#: and since the force is the exact gradient (issue 14) 1 of 3 seeds already at 0.012
#: (seed 1 at 1440 s), none at 0.008 (lambda 0.99, 1.01, 0.99).
DEFAULT_Q = {"triangle": 0.008, "square": 0.004}


def way_system_dict(kind: str = "triangle", **kw) -> dict:
    """A way-system scenario in the YAML format of docs/scenario_format.md: open ground
    (no walls), an entry at each corner, one Poisson flow of ``rate`` walkers/s per
    ordered pair of entries (from a disc of ``source_radius`` around one corner to the
    other corner, arrival within ``goal_radius``), trail field on. The geometry is also
    written to ``metrics.way_system`` for ``trail_metrics``."""
    unknown = set(kw) - set(WAY_DEFAULTS)
    if unknown:
        raise ValueError(f"unknown way-system setting(s) {sorted(unknown)}; known: "
                         f"{sorted(WAY_DEFAULTS)}")
    o = {**WAY_DEFAULTS, **kw}
    if o["q"] is None:
        o["q"] = DEFAULT_Q.get(kind, 0.004)
    a, m = float(o["a"]), float(o["margin"])
    e = entry_points(kind, a, m)
    hi = e.max(0) + m
    names = "ABCD"
    flows = []
    for i in range(len(e)):
        for j in range(len(e)):
            if i == j:
                continue
            flows.append({"name": f"{names[i]}->{names[j]}",
                          "source": {"circle": [float(e[i, 0]), float(e[i, 1]),
                                                float(o["source_radius"])]},
                          "goals": [{"circle": [float(e[j, 0]), float(e[j, 1]),
                                                float(o["goal_area"])]}
                                    if o["goal_area"] > 0 else
                                    {"point": [float(e[j, 0]), float(e[j, 1])]}],
                          "goal_radius": float(o["goal_radius"]),
                          "on_arrival": "remove", "rate": float(o["rate"]),
                          "process": "poisson"})
    n_pairs = len(e) * (len(e) - 1)
    return {
        "name": kind,
        "description": f"Way system between {len(e)} entry points at the corners of a "
                       f"{kind} of side {a:g} m; {o['rate']:g} walkers/s for each of the "
                       f"{n_pairs} ordered pairs; trails with q = {o['q']:g} 1/s, "
                       f"T = {o['T']:g} s.",
        "seed": int(o["seed"]),
        "duration": float(o["duration"]),
        "model": "social_force",
        "world": {"bounds": [0.0, 0.0, float(hi[0]), float(hi[1])]},
        # the set the way-system study was measured with (the package defaults before
        # issue 14: [HM95] values, ellipse along the velocity, no fluctuations)
        "social_force": {"preset": "hm95", "ellipse_axis": "velocity", "noise": 0.0,
                         "step_time": float(o["step_time"])},
        "trail": {"enabled": True, "q": float(o["q"]), "T": float(o["T"]),
                  "resolution": float(o["resolution"]), "stride": int(o["stride"]),
                  "sigma": float(o["sigma"]), "cutoff": float(o["cutoff"]),
                  **({"coupling": "direction", "attractiveness": float(o["attractiveness"]),
                      "visibility": float(o["visibility"]), "sideways": bool(o["sideways"])}
                     if o["coupling"] == "direction" else {}),
                  **({"saturation": float(o["saturation"])} if o["saturation"] else {})},
        "flows": flows,
        "metrics": {"way_system": {"kind": kind, "side": a,
                                   "entries": e.tolist(), "rate": float(o["rate"])}},
    }


def way_system_scenario(kind: str = "triangle", **kw):
    """``way_system_dict`` validated by the scenario loader (``Scenario``)."""
    return scenario_from_dict(way_system_dict(kind, **kw), source=f"<way system {kind}>")


def way_geometry(scenario) -> dict | None:
    """(kind, side, entries, rate) of a way-system scenario from its
    ``metrics.way_system``; None for any other scenario."""
    ws = scenario.metrics.get("way_system")
    if ws:
        return {"kind": ws["kind"], "side": float(ws["side"]),
                "entries": np.asarray(ws["entries"], float),
                "rate": float(ws.get("rate", 0.0))}
    return None


_YAML_HEAD = {
    "triangle": """# Way system between three entry points [HMS94] "Trail formation of pedestrians":
# the corners A, B, C of an equilateral triangle of side {a:g} m on open ground (no walls).
# Each entry is one Poisson flow ({rate:g} walkers/s) per destination among the other
# two; walkers appear within {sr:g} m of their corner and leave {arr:g} m before the
# destination's. Trails: footprints Q_a = -q V_a{{b}} (prod) of range sigma = {sigma:g} m,
# durability T = {T:g} s, q = {q:g} 1/s (1 of 3 seeds collapses at q = 0.012;
# docs/trails.md). Direct way system 3a = {ld:.0f} m, minimal (Steiner star)
# sqrt(3) a = {lm:.0f} m. Run: python -m ped_sim_ros.studies.way_systems run
# config/triangle.yaml --picture tri.png   (or: ped-sim run config/triangle.yaml
# --headless --picture tri.png)
# The 1 m footprint is wider than the repulsion's 0.3 m, so the paper's identity
# Q = -q V_int (prod: a footprint is the walker's own repulsion potential) does not
# hold here: a choice for way systems to form (docs/trails.md, "What does not
# happen", has what the paper's footprint gives; docs/physics.md, Trail potential).
# Generated by ped_sim_ros.studies.way_systems.scenarios.write_way_yaml("triangle", path).
""",
    "square": """# Way system between four entry points [HMS94] "Trail formation of pedestrians":
# the corners A, B, C, D of a square of side {a:g} m on open ground (no walls). Each
# entry is one Poisson flow ({rate:g} walkers/s) per destination among the other three;
# walkers appear within {sr:g} m of their corner and leave {arr:g} m before the
# destination's. Trails: footprint range sigma = {sigma:g} m, durability T = {T:g} s,
# q = {q:g} 1/s (the crossing of the diagonals collapses from q ~ 0.008;
# docs/trails.md). Direct way system (4 + 2 sqrt 2) a = {ld:.0f} m, minimal (Steiner
# tree) (1 + sqrt 3) a = {lm:.0f} m. Run: python -m ped_sim_ros.studies.way_systems
# run config/square.yaml --picture sq.png
# The 1 m footprint is wider than the repulsion's 0.3 m, so the paper's identity
# Q = -q V_int (prod: a footprint is the walker's own repulsion potential) does not
# hold here: a choice for way systems to form (docs/trails.md, "What does not
# happen", has what the paper's footprint gives; docs/physics.md, Trail potential).
# Generated by ped_sim_ros.studies.way_systems.scenarios.write_way_yaml("square", path).
"""}


def write_way_yaml(kind: str, path: str, **kw) -> str:
    """Write ``way_system_dict(kind, **kw)`` as a commented scenario file (how
    config/triangle.yaml and config/square.yaml were made)."""
    def f(v):
        return f"{v:.3f}".rstrip("0").rstrip(".")
    d = way_system_dict(kind, **kw)
    t, ws = d["trail"], d["metrics"]["way_system"]
    o = {**WAY_DEFAULTS, **kw}
    a = ws["side"]
    lines = [_YAML_HEAD[kind].format(
        a=a, rate=ws["rate"], sr=o["source_radius"], arr=o["goal_area"] + o["goal_radius"],
        sigma=t["sigma"], T=t["T"], q=t["q"], ld=reference_length(kind, a, "direct"),
        lm=reference_length(kind, a, "minimal"))]
    lines.append(f"name: {d['name']}")
    lines.append("description: >\n" + textwrap.indent(textwrap.fill(d["description"], 84),
                                                      "  "))
    lines.append(f"seed: {d['seed']}")
    lines.append(f"duration: {f(d['duration'])}   # ~6 T: the way system settles in 2-3 T")
    lines.append("model: social_force")
    lines.append(f"world:\n  bounds: [{', '.join(f(v) for v in d['world']['bounds'])}]"
                 f"   # corners {f(o['margin'])} m inside; no walls")
    lines.append("social_force:   # the set this study was measured with (docs/trails.md)\n"
                 "  preset: hm95\n  ellipse_axis: velocity\n  noise: 0\n"
                 f"  step_time: {f(d['social_force']['step_time'])}"
                 "   # HM95: the footprint ellipse reaches v * 2 s ahead")
    lines.append("trail:\n  enabled: true\n"
                 f"  q: {t['q']:g}          # 1/s, strength of new footprints (prod)\n"
                 f"  T: {f(t['T'])}            # s, durability (diffgl)\n"
                 f"  sigma: {f(t['sigma'])}          # m, footprint range (the repulsion's "
                 "0.3 m: no way system forms)\n"
                 f"  cutoff: {f(t['cutoff'])}         # m, stamps cut at b = 5 sigma\n"
                 f"  resolution: {f(t['resolution'])}   # m, cells of sigma / 2\n"
                 f"  stride: {t['stride']}          # a stamp every 4 steps (0.27 m apart), "
                 "weight 4 dt")
    lines.append("flows:")
    for fl in d["flows"]:
        src = fl["source"]["circle"]
        g = fl["goals"][0]
        gk, gv = next(iter(g.items()))
        s_txt = ", ".join(f(v) for v in src)
        g_txt = ", ".join(f(v) for v in gv)
        lines.append(f"  - {{name: {fl['name']}, source: {{circle: [{s_txt}]}},"
                     f" goals: [{{{gk}: [{g_txt}]}}],\n"
                     f"     goal_radius: {f(fl['goal_radius'])}, on_arrival: remove, "
                     f"rate: {fl['rate']:g}, process: poisson}}")
    ent = ", ".join("[" + ", ".join(f(v) for v in p) + "]" for p in ws["entries"])
    lines.append("metrics:\n  way_system:   # read by way_systems.run.trail_metrics\n"
                 f"    kind: {kind}\n    side: {f(a)}\n    rate: {ws['rate']:g}\n"
                 f"    entries: [{ent}]")
    text = "\n".join(lines) + "\n"
    with open(path, "w") as fh:
        fh.write(text)
    return path
