"""The results page: markdown for the experiments (``studies.registry``), one section per
experiment, printed by ``ped-sim experiment NAME`` and assembled into ``docs/results.md``
by ``ped-sim experiment all --out docs/results``. Every number comes from the result dicts
of the run that writes the page.
"""
from __future__ import annotations

import os
import textwrap

from ped_sim_ros.studies.bottleneck import BN_WIDTHS
from ped_sim_ros.studies.fundamental import FD_DENSITIES
from ped_sim_ros.studies.page_format import (image_link, mean_sd, num, params_line, verdict,
                                             yes)
from ped_sim_ros.studies.page_params import md_params
from ped_sim_ros.studies.page_pedpy import (bn_method, bn_pedpy_table, fd_method,
                                            fd_voronoi_table)
from ped_sim_ros.studies.page_trails import md_nondirected, md_trails, trail_kind
from ped_sim_ros.studies.results import stamp
from ped_sim_ros.studies.sets import CALIBRATED, PARAMETER_SETS


# --------------------------------------------------------------------------- sections

def md_lanes(r, out):
    s = r["summary"]
    rows = "\n".join(
        f"| {d['density']:g} | {d['n'] // 2} | {d['Y']:.2f} | {d['Y_control']:.2f} | "
        f"{d['Phi']:.2f} | {d['Phi_control']:.2f} | {d['Y_excess_norm']:.2f} | "
        f"{d['Phi_excess_norm']:.2f} |" for d in r["density_sweep"])
    return f"""## Lanes in counterflow (paper Fig. 2)

Scenario `config/lanes.yaml`: periodic corridor 50 x 10 m, 75 walkers east + 75 west,
placed uniformly at random, {r['duration_s']} s, {r['seeds']} seeds. Parameters
({r['set'] or 'scenario'}): {params_line(r['params'])}.
Measured every 2 s: band index Y (Yamori 1998, strips 0.3 m stepped by 0.1 m, weighted
form; `metrics.band_index`) and Rex–Löwen Φ (Δ = 0.6 m over the whole corridor;
`metrics.lane_order`); means over {r['window_s'][0]}–{r['window_s'][1]} s. Control: the same
run with the pedestrian repulsion off (V0 = 0).

{image_link(r, out)}{image_link(r, out, 1)}
| | social force | control V0 = 0 | at t = 0 |
|---|---|---|---|
| band index Y | {mean_sd(s['Y'])} | {mean_sd(s['Y_control'])} | {mean_sd(s['Y0'])} |
| Rex–Löwen Φ | {mean_sd(s['Phi'])} | {mean_sd(s['Phi_control'])} | {mean_sd(s['Phi0'])} |

(mean ± sd [min, max] over seeds.) Criteria: {verdict(r['verdict'])}.
{_variants_lanes(r)}
Reference: the paper shows lanes "above a critical pedestrian density" (no numbers;
HM95 gives snapshots only); the random-mixture level is the control's.

Density dependence (same corridor, walkers per direction = density x 250 m², 2 seeds,
each against its own V0 = 0 control;
"excess" = (X − X_control)/(1 − X_control)):

| density /m² | walkers per direction | Y | Y control | Φ | Φ control | Y excess | Φ excess |
|---|---|---|---|---|---|---|---|
{rows}

{_lanes_density_reading(r['density_sweep'])}
"""


def _variants(r, what: str, header: str, cells) -> str:
    """The table of the experiment's variants (the default set, both ellipse axes):
    ``header`` the measured columns, ``cells(x)`` their values for variant x."""
    v = r.get("variants") or {}
    if not v:
        return ""
    rows = "\n".join(f"| {n} ({x['params']['ellipse_axis']} axis) | " + " | ".join(cells(x))
                     + f" | {yes(all(x['verdict'].values()))} |" for n, x in v.items())
    return f"""
The same {what} with the default set and both ellipse axes (same seeds):

| set | {header} | criteria met |
|{'---|' * (len(header.split(' | ')) + 2)}
{rows}
"""


def _variants_lanes(r) -> str:
    return _variants(r, "corridor", "band index Y | Rex–Löwen Φ",
                     lambda x: (mean_sd(x["Y"]), mean_sd(x["Phi"])))


def _variants_door(r) -> str:
    return _variants(r, "rooms", "1 m: passings | 1 m: reversals | 1 m: z | 3 m: z",
                     lambda x: (mean_sd(x["passings"], 1), mean_sd(x["reversals"], 1),
                                mean_sd(x["z"]), mean_sd(x["z_3m"])))


def _lanes_density_reading(dens) -> str:
    ex_y = [d["Y_excess_norm"] for d in dens]
    lo, hi = dens[0], dens[ex_y.index(max(ex_y))]
    if ex_y[0] >= 0.5 * max(ex_y):
        return (f"The normalised excess is already {ex_y[0]:.2f} at {lo['density']:g} /m² "
                f"({lo['n'] // 2} walkers per direction; largest {max(ex_y):.2f} at "
                f"{hi['density']:g} /m²) and falls to {ex_y[-1]:.2f} at "
                f"{dens[-1]['density']:g} /m². A lower critical density below which no "
                "lanes form is not seen in this corridor and window: with 50 m of periodic "
                "corridor every walker meets the opposite stream many times within 60 s, "
                "so even sparse walkers end up in separate strips. At low density both "
                "order parameters are high for the control too (few walkers per strip), "
                "which is why the table normalises by it. The paper's \"above a critical "
                "density\" is therefore not reproduced as a threshold here.")
    return (f"The normalised excess rises from {ex_y[0]:.2f} at {lo['density']:g} /m² to "
            f"{max(ex_y):.2f} at {hi['density']:g} /m²: lanes need a minimum density, "
            "as the paper says.")


def md_door(r, out):
    rows = "\n".join(
        f"| {b['width']:g} | {mean_sd(b['passings'], 1)} | {mean_sd(b['reversals'], 1)} | "
        f"{mean_sd(b['z'])} | {num(b['mean_burst']['mean'], 1)} |" for b in r["by_width"])
    return f"""## Oscillations at a narrow door (paper Fig. 3)

Scenario `config/door.yaml`: two 10 x 10 m rooms, zero-thickness partition at x = 10 with
a centred door, 50 walkers in each room heading for the far part of the other room,
{r['duration_s']} s, {r['seeds']} seeds per width. Parameters ({r['set'] or 'scenario'}):
{params_line(r['params'])}. A passing is a walker's first crossing of the door line;
their signs in time order are tested for clustering with the Wald–Wolfowitz runs test
(`metrics.runs_test`: z = (runs − μ)/σ; z ≪ 0 = same-direction passings come in bursts).
Control: the wide door, where both directions pass at once.

{image_link(r, out)}{image_link(r, out, 1)}
| door width m | passings | reversals | runs-test z | mean burst length |
|---|---|---|---|---|
{rows}

Criteria: {verdict(r['verdict'])}.
{_variants_door(r)}
Reference: the paper's description ("the
door is subsequently captured by pedestrians who intend to pass the door into the
opposite direction ... the change of the passing direction may occur several times"); no
published frequencies.
"""


def md_crossing(r, out):
    rows = []
    for name, c in r["conditions"].items():
        s = c["summary"]
        rows.append(f"| {name} | {mean_sd(s['ratio'])} | {mean_sd(s['tau'], 1)} | "
                    f"{mean_sd(s['dwell'], 1)} | {mean_sd(s['rms_window'])} | "
                    f"{num(s['sign_changes']['mean'], 1)} | {num(s['walkers_mean']['mean'], 0)} |")
    rows = "\n".join(rows)
    return f"""## Roundabout traffic at an intersection (paper Fig. 4)

Scenario `config/crossing.yaml`: two 4 m corridors crossing in a 40 x 40 m plus, four
Poisson inflows of {r['rate_per_flow']:g} walkers/s (one from each end to the opposite
end), {r['duration_s']:g} s, {r['seeds']} seeds. Parameters ({r['set'] or 'scenario'}):
{params_line(r['params'])}.

Measure. Ω = ⟨ẑ·(r − c) × v /(|r − c||v|)⟩ over the walkers inside the 4 x 4 m crossing
square every 0.5 s (`metrics.rotation_order`; +1 = all anticlockwise). Even walkers going
straight through contribute to Ω (one keeping right of the centre gives Ω > 0), so a
single window of large |Ω| proves little; what distinguishes a roundabout is that the
rotation *persists longer than the walkers who make it*. Hence: τ = correlation time of
Ω(t) after 60 s (`metrics.correlation_time`, 1/e), dwell = mean time a walker spends in
the square (Little's law: mean count x time / walkers seen), and their ratio τ/dwell.
Also: rms of 10 s window means of Ω and the number of sign changes between consecutive
windows (changes of the sense of rotation). Controls: repulsion off (walkers cross
independently), only two perpendicular flows (no counterflow), and the calibrated set of
lanes/door.

{image_link(r, out)}{image_link(r, out, 1)}
| condition | τ/dwell | τ s | dwell s | rms of 10 s Ω | sign changes (of 54 windows) | walkers in world |
|---|---|---|---|---|---|---|
{rows}

Criteria: {verdict(r['verdict'])} (largest control ratio {num(r['control_ratio_max'])}).

{_crossing_reading(r)}
"""


def _crossing_reading(r) -> str:
    c = r["conditions"]
    m = c["four flows"]["summary"]
    v = r["verdict"]
    if all(v.values()):
        txt = (f"Reading: with four flows the rotation in the crossing lasts "
               f"{m['ratio']['mean']:.1f} dwell times (controls at most "
               f"{r['control_ratio_max']:.2f}) and its sense changes "
               f"{m['sign_changes']['mean']:.0f} times in 54 windows: roundabout traffic "
               f"for certain time periods with changing sense of rotation, as the paper "
               f"describes. It is modest: the rms of 10 s window means is "
               f"{m['rms_window']['mean']:.2f}, so |Ω| rarely reaches 0.3.")
    else:
        txt = ("Reading: the roundabout criteria are not all met in this run "
               f"({verdict(v)}); the paper's roundabouts are not reproduced here.")
    cal = c.get("four flows, calibrated set")
    if cal:
        s = cal["summary"]
        txt += (f" With the calibrated set (step_time {CALIBRATED['step_time']:g} s, V0 "
                f"{CALIBRATED['V0']:g} m²/s²) τ/dwell is "
                f"{s['ratio']['mean']:.2f} and {s['walkers_mean']['mean']:.0f} walkers "
                f"are in the world (four flows: {m['walkers_mean']['mean']:.0f})"
                + (": the crossing jams at this inflow." if s["walkers_mean"]["mean"] >
                   2 * m["walkers_mean"]["mean"] else ".")
                + " This is why crossing.yaml names its own parameters.")
    return txt


def md_fundamental(r, out):
    names = list(r["curves"])
    hdr = "| nominal ρ /m² | " + " | ".join(
        f"{n}: ρ measured, v m/s (vs Weidmann)" for n in names) + " | Weidmann v at ρ measured (first set) |"
    sep = "|---" * (len(names) + 2) + "|"
    lines = []
    for i, rho in enumerate(FD_DENSITIES):
        cells = []
        for n in names:
            row = r["curves"][n]["rows"][i]
            cells.append(f"{row['density']:.2f}, {row['speed']:.2f} ({num(row['rel_err'], pct=True)})")
        w = r["curves"][names[0]]["rows"][i]["weidmann"]
        lines.append(f"| {rho:g} | " + " | ".join(cells) + f" | {w:.2f} |")
    ver = "\n".join(f"- {n}: {verdict(c['verdict'])} ({params_line(c['params'])})"
                    for n, c in r["curves"].items())
    return f"""## Fundamental diagram (Weidmann 1993)

Unidirectional periodic corridor 30 x 5 m with walls along both sides, walkers start on
a jittered lattice at their desired speeds (N(1.34, 0.26²) truncated to [0.5, 2.2]),
{r['seeds']} seeds per density.
{fd_method(r)}
Reference: Weidmann's curve in Kladek form,
v(ρ) = 1.34 {{1 − exp[−1.913 (1/ρ − 1/5.4)]}} m/s (docs/physics.md, Empirical anchors),
evaluated at the measured classic density.

{image_link(r, out)}
{hdr}
{sep}
{chr(10).join(lines)}

Criteria (docs/physics.md, Validation E1): speed decreasing; |v/v_W − 1| ≤ 20 % up to 2 /m²
(the issue's bound; the first study allowed 35 % above 1.5 /m²).
{ver}

{fd_voronoi_table(r, FD_DENSITIES)}
The elliptical potential of Eq7 points along the walking direction, so in a
unidirectional stream a walker is pushed *forward* by the one behind as much as it is
held back by the one ahead; with short ellipses (0.4 s) the speed hardly drops with
density. Longer ellipses, a stronger repulsion and a weaker weight of influences from
behind (c) restore the drop. Above about 2 /m² the soft potential lets walkers
overlap and the stream becomes unstable (docs/physics.md, Limits of the model): not a regime this model is
meant for.
"""


def md_bottleneck(r, out):
    lines = []
    for name, c in r["curves"].items():
        cells = " | ".join(
            f"{num(row['flow']['mean'])} ({num(row['specific'])})"
            + (f" clogged {row['clogged_seeds']}/{len(row['passed'])}" if row['clogged_seeds'] else "")
            for row in c["rows"])
        f = c["fit"]
        b0 = num(c["b0"])
        lines.append(f"| {name} | {cells} | {num(f['slope'])} | {b0} | {num(f['r2'], 3)} |")
    widths = " | ".join(f"b = {w:g} m: J 1/s (J/b)" for w in BN_WIDTHS)
    sep = "|---" * (len(BN_WIDTHS) + 4) + "|"
    ver = "\n".join(f"- {n}: {verdict(c['verdict'])}" for n, c in r["curves"].items())
    return f"""## Bottleneck flow

{r['walkers']} walkers leave a 10 x 10 m room through a centred exit of width b into a
2 m corridor; flow J at the corridor's end from the 10 % to the 80 % passing
("clogged" = fewer than 80 % passed in 120 s), {r['seeds']} seeds.
{bn_method(r)}
Reference: specific flow about {r['reference_range'][0]}–{r['reference_range'][1]}
persons/(m s) and flow linear in width (Seyfried et al. 2009 ~1.9 /(m s) for
b ≈ 0.8–1.2 m [value from recollection, docs/physics.md, Empirical anchors]; Kretz et al. 2006; Liao et al.
2014: linear up to 5 m).

{image_link(r, out)}
| set | {widths} | slope 1/(m s) | b0 = −intercept/slope m | R² |
{sep}
{lines and chr(10).join(lines)}

Criteria: {chr(10)}{ver}

{bn_pedpy_table(r, BN_WIDTHS)}
The fit runs over the widths where no seed clogged. The flow is linear in width but
not proportional to it: J ≈ slope · (b − b0). The offset b0 is the width the wall
potential U0 exp(−d/R) takes away at the two door posts (with R = 0.2 m a walker
facing a 0.8 m gap feels 2 x 50 e^(−2.5) m/s² backwards from the posts, more than the
driving v0/τ = 2.7 m/s²); a shorter wall range R shrinks b0. The slope is the flow per
metre of *usable* width.
"""


SECTIONS = {"lanes": md_lanes, "door": md_door, "crossing": md_crossing,
            "fundamental": md_fundamental, "bottleneck": md_bottleneck, "params": md_params,
            "trails": md_trails, "nondirected": md_nondirected}


def section_md(res: dict, out: str | None) -> str:
    return SECTIONS[res["name"]](res, out)


# --------------------------------------------------------------------------- page

def _sets_table() -> str:
    keys = ("step_time", "V0", "sigma", "tau", "c", "phi_deg", "U0", "R", "ellipse_axis",
            "noise")
    names = list(PARAMETER_SETS)

    def cell(v):
        return v if isinstance(v, str) else f"{v:g}"
    lines = [f"| {k} | " + " | ".join(cell(PARAMETER_SETS[n][k]) for n in names) + " |"
             for k in keys]
    return ("| parameter | " + " | ".join(names) + " |\n|---" * 1 + "|---" * len(names)
            + "|\n" + "\n".join(lines))


def _summary_rows(results: dict) -> str:
    rows = []
    r = results.get("lanes")
    if r:
        s = r["summary"]
        rows.append(f"| lanes (Fig. 2), {r['set'] or 'scenario'} | band index Y / Rex–Löwen Φ, 60–180 s | "
                    f"{s['Y']['mean']:.2f} / {s['Phi']['mean']:.2f} | control V0 = 0: "
                    f"{s['Y_control']['mean']:.2f} / {s['Phi_control']['mean']:.2f} | "
                    f"{yes(all(r['verdict'].values()))} |")
        for n, v in (r.get("variants") or {}).items():
            rows.append(f"| lanes, {n} | Y / Φ | "
                        f"{v['Y']['mean']:.2f} / {v['Phi']['mean']:.2f} | as above | "
                        f"{yes(all(v['verdict'].values()))} |")
    r = results.get("door")
    if r:
        one = next(b for b in r["by_width"] if b["width"] == 1.0)
        w = r["by_width"][-1]
        rows.append(f"| door oscillation (Fig. 3), {r['set'] or 'scenario'} | 1 m door: runs-test z, reversals | "
                    f"z {one['z']['mean']:.1f} (worst {one['z']['max']:.1f}), "
                    f"{one['reversals']['mean']:.0f} reversals | {w['width']:g} m door: z "
                    f"{w['z']['mean']:+.1f} | {yes(all(r['verdict'].values()))} |")
        for n, v in (r.get("variants") or {}).items():
            rows.append(f"| door, {n} | 1 m: z, reversals | "
                        f"z {v['z']['mean']:.1f}, {v['reversals']['mean']:.0f} reversals | "
                        f"3 m door: z {v['z_3m']['mean']:+.1f} | "
                        f"{yes(all(v['verdict'].values()))} |")
    r = results.get("crossing")
    if r:
        c = r["conditions"]
        rows.append(f"| roundabouts (Fig. 4), {r['set'] or 'scenario'} | τ_Ω / dwell | "
                    f"{c['four flows']['summary']['ratio']['mean']:.2f} | controls ≤ "
                    f"{r['control_ratio_max']:.2f} | {yes(all(r['verdict'].values()))} |")
        for n, cc in c.items():
            if n.endswith(" set") and "default" in n:
                ratio = cc["summary"]["ratio"]["mean"]
                rows.append(f"| roundabouts, {n[len('four flows, '):]} | τ_Ω / dwell | "
                            f"{ratio:.2f} | ≥ 0.8 | {yes(ratio >= 0.8)} |")
    r = results.get("fundamental")
    if r:
        for n, c in list(r["curves"].items())[:2]:
            errs = ", ".join(f"{100 * x['rel_err']:+.0f}" for x in c["rows"])
            rows.append(f"| fundamental diagram, {n} | speed vs Weidmann, % at "
                        f"{', '.join(f'{d:g}' for d in FD_DENSITIES)} /m² | {errs} | "
                        f"Weidmann 1993 | {yes(all(c['verdict'].values()))} |")
    r = results.get("bottleneck")
    if r:
        for n, c in list(r["curves"].items())[:2]:
            sp = ", ".join(num(x["specific"]) if x["specific"] is not None else "clogged"
                           for x in c["rows"])
            rows.append(f"| bottleneck, {n} | J/b /(m s) at b = "
                        f"{', '.join(f'{w:g}' for w in BN_WIDTHS)} m; R² | {sp}; R² "
                        f"{num(c['fit']['r2'], 3)} | 1.2–2.0, linear | "
                        f"{yes(all(c['verdict'].values()))} |")
    r = results.get("params")
    if r:
        for c in r["cards"][:2]:
            m = c["measures"]
            ho = ", ".join("no" if t is None else f"{t:.1f} s" for t in m["head_on_passed_s"])
            rows.append(f"| head-on pair, {c['label']} | passes (time) | {ho} | ≤ 10 s | "
                        f"{yes(c['ok']['head_on'])} |")
            rows.append(f"| walls, {c['label']} | walkers through a wall (door scene) | "
                        f"{m['wall_violations']} | 0 | {yes(c['ok']['walls'])} |")
    r = results.get("nondirected")
    if r:
        rows.append(f"| non-directed trails (Fig. 5) | D_crit measured / theory | "
                    f"{num(r['ratio_measured_theory'])} | 1 (linear stability) | – |")
    r = results.get("trails")
    if r:
        for sw in r["summary"]:
            if sw["kind"] != "triangle":
                continue
            lam = [x["lambda_mean"] for x in sw["rows"] if x.get("lambda_mean") is not None]
            if lam:
                rows.append(f"| trails, triangle, {trail_kind(sw)} | λ, smallest → "
                            f"largest {sw['key']} | {lam[0]:.2f} → {lam[-1]:.2f} | "
                            f"1 (direct) → 0 (minimal), HKM97 | – |")
    return "\n".join(rows)


def _provenance(results: dict, out: str) -> str:
    """The header's lines on where the sections come from: the stamp most sections share
    (``studies.results.stamp``; none: this run of ``ped-sim experiment all``), then the
    sections regenerated since."""
    names = [n for n in SECTIONS if n in results]
    stamps = {n: results[n].get("generated") for n in names}
    key = lambda g: (g["command"], g["date"], g["commit"])  # noqa: E731
    given = [g for g in stamps.values() if g]
    if given:
        counts = {}
        for g in given:
            counts[key(g)] = counts.get(key(g), 0) + 1
        base = max(given, key=lambda g: (" all " in f"{g['command']} ", counts[key(g)]))
    else:
        base = stamp(f"ped-sim experiment all --out {os.path.normpath(out)}")
    wall = sum(results[n].get("wall_s", 0) for n in names)
    text = (f"Generated by `{base['command']}` (do not edit by hand:\nrerun it) on "
            f"{base['date']}, commit {base['commit']},\n{base['cpus'] or '?'} CPUs, "
            f"Python {base['python']}; {wall:.0f} s of wall time.")
    later = [(n, g) for n, g in stamps.items() if g and key(g) != key(base)]
    if later:
        text += "\n" + textwrap.fill("Regenerated since: " + "; ".join(
            f"{n} by `{g['command']}` on {g['date']}, commit {g['commit']}"
            for n, g in later) + ".", 88, break_on_hyphens=False, break_long_words=False)
    return text


def write_page(results: dict, out: str) -> str:
    """docs/results.md (``out`` + '.md') from the results of ``ped-sim experiment all``
    (or results.json with sections regenerated since, ``studies.results``)."""
    page = os.path.normpath(out) + ".md"
    head = f"""# Validation results

{_provenance(results, out)}
Each section: the figure, the measured numbers, the reference and its source, the
parameter set. Code: `ped_sim_ros/studies/` (one module per experiment: runs, controls,
figures), `ped_sim_ros/core/metrics.py` (order parameters),
`ped_sim_ros/trajectories/pedpy_metrics.py` (what PedPy measures: fundamental diagram,
bottleneck), `test/test_phenomena.py` (the same phenomena as short tests with
thresholds). Formulas and sources: docs/physics.md.

## Parameter sets

| | | |
|---|---|---|
| default | `SocialForceParams()`, chosen by the search of "One parameter set" | `sim_node`'s defaults, the bundled scenarios unless they name a preset |
| default, other axis | the same with the other ellipse axis of Eq7 (`ellipse_axis: desired`, speed times e_b: the paper's Eq7 as written; the default's `velocity` is the paper's text, "directed into the direction of motion") | shown beside the default everywhere |
| HM95 | the published values (Helbing & Molnár 1995), Eq7 as written (desired axis), no fluctuations | `preset: hm95` |
| HM95, step_time 0.4 s | ellipse step of later implementations, velocity axis | `preset: hm95_step04` |
| calibrated | best set of the first parameter study | `preset: calibrated` |

{_sets_table()}

All: desired speeds N(1.34, 0.26²) truncated to [0.5, 2.2] m/s, v_max = 1.3 v0, field of
view 2φ = 200°, integration step 0.05 s, interaction cutoff b ≤ 2 m; noise is the
fluctuation strength of Eq1 (m/s^1.5).

## Summary

| phenomenon / data | measure | measured | reference / control | criteria met |
|---|---|---|---|---|
{_summary_rows(results)}

"""
    body = "\n".join(section_md(results[n], out) for n in SECTIONS if n in results)
    os.makedirs(os.path.dirname(os.path.abspath(page)), exist_ok=True)
    with open(page, "w", encoding="utf-8") as fh:
        fh.write(head + body)
    return page
