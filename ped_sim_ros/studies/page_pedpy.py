"""The PedPy parts of the results page (``studies.page``): what the fundamental diagram
and the bottleneck measure with PedPy (trajectories/pedpy_metrics.py), and the tables
of PedPy's second measurement beside the first: Voronoi density and speed beside the
classic ones, PedPy's ``compute_flow`` beside the steady flow. Every number comes from
the result dicts; results without these fields (written before the experiments
measured with PedPy) get no table.
"""
from __future__ import annotations

import math
import textwrap


def _pct(x) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{100 * x:+.1f} %"


def _fill(text: str) -> str:
    return textwrap.fill(text, 88, break_on_hyphens=False, break_long_words=False)


def fd_method(r) -> str:
    """How the fundamental diagram is measured (the section's method paragraph)."""
    return _fill(f"A frame every 1 s, measured with {r.get('measured_with', 'PedPy')} in the "
            "measurement area 1 m off the walls (x 0–30 m, y 1–4 m; the walls keep "
            "walkers away from them, so the global density understates the crowding), "
            "frames of 30–90 s: "
            "classic density ρ = walkers in the area / its area "
            "(`compute_classic_density`) and mean speed v = mean over the walkers in the "
            "area of (x(t+1 s) − x(t−1 s)) / 2 s along the corridor "
            "(`compute_individual_speed`, `compute_mean_speed_per_frame`); beside them the "
            "Voronoi density ρ_V and speed v_V (`compute_voronoi_density`, "
            "`compute_voronoi_speed`, cells of the periodic crowd: the walkers' images at "
            "±30 m take part).")


def fd_voronoi_table(r, densities) -> str:
    """Voronoi density and speed per set and nominal density, relative to the classic
    ones; a closing sentence with the largest differences."""
    names = [n for n, c in r["curves"].items()
             if all("density_voronoi" in row for row in c["rows"])]
    if not names:
        return ""
    hdr = "| nominal ρ /m² | " + " | ".join(
        f"{n}: ρ_V, v_V (vs ρ, v)" for n in names) + " |"
    sep = "|---" * (len(names) + 1) + "|"
    lines, drho, dv = [], [], []
    for i, rho in enumerate(densities):
        cells = []
        for n in names:
            row = r["curves"][n]["rows"][i]
            a = row["density_voronoi"] / row["density"] - 1
            b = row["speed_voronoi"] / row["speed"] - 1
            drho.append((a, n, row))
            dv.append(b)
            cells.append(f"{row['density_voronoi']:.2f}, {row['speed_voronoi']:.2f} "
                         f"({_pct(a)}, {_pct(b)})")
        lines.append(f"| {rho:g} | " + " | ".join(cells) + " |")
    lo, n_lo, row_lo = min(drho, key=lambda x: x[0])
    hi = max(x[0] for x in drho)
    text = (f"The Voronoi densities lie {_pct(lo)} to {_pct(hi)} from the classic ones, "
            f"the Voronoi speeds {_pct(min(dv))} to {_pct(max(dv))} from the mean speeds "
            "(a Voronoi speed weights each walker by its cell, so walkers with more room "
            "count more).")
    crowded = row_lo["density"] / row_lo["density_nominal"] - 1
    if lo < -0.05 and crowded > 0.05:
        text += (f" The largest difference, {n_lo} at {row_lo['density_nominal']:g} /m², "
                 f"is where the classic density in the area is {_pct(crowded)} above the "
                 "corridor's mean: the walkers keep to the middle, the cells of those near "
                 "the area's long edges reach far into the empty margins along the walls, "
                 "so only part of each counts inside the area, while the classic count "
                 "takes every walker in it whole.")
    return (f"Voronoi measurement (PedPy) beside the classic one:\n\n{hdr}\n{sep}\n"
            + "\n".join(lines) + "\n\n" + _fill(text) + "\n")


def bn_method(r) -> str:
    """How the bottleneck flow is measured (the section's method paragraph)."""
    return _fill(f"Measured with {r.get('measured_with', 'PedPy')} on frames of every step "
            "(0.05 s) at the line x = 12 m across the world (the corridor's end): the "
            "crossing times and N-t curve (`compute_n_t`), the steady flow J from the "
            "10 % to the 80 % passing (`metrics.steady_flow` on those crossings: PedPy "
            "selects no phase by passing number) and beside it PedPy's flow over the "
            "same passings (`compute_flow` on the N-t curve of the walkers who passed "
            f"10 %-th to 80 %-th, windows of {r.get('window_s', 5):g} s, their mean).")


def bn_pedpy_table(r, widths) -> str:
    """PedPy's windowed flow per set and width, relative to J."""
    curves = {n: c for n, c in r["curves"].items()
              if all("flow_pedpy" in row for row in c["rows"])}
    if not curves:
        return ""
    hdr = "| set | " + " | ".join(f"b = {w:g} m" for w in widths) + " |"
    sep = "|---" * (len(widths) + 1) + "|"
    lines, rel, means = [], [], []
    for name, c in curves.items():
        cells = []
        for row in c["rows"]:
            m, d = row["flow_pedpy"]["mean"], row["pedpy_rel"]
            if m is None:
                cells.append("–")
                continue
            rel += [d["min"], d["max"]]
            means.append(d["mean"])
            cells.append(f"{m:.2f} ({_pct(d['mean'])})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    reading = ""
    if rel:
        reading = f"Per run PedPy's mean lies {_pct(min(rel))} to {_pct(max(rel))} from J"
        reading += ((", above it on average at every width: PedPy leaves out the last, "
                     "incomplete window, which in a draining room holds the slowest "
                     "passings of the phase.") if min(means) > 0 else ".")
        reading = "\n\n" + _fill(reading)
    missed = sum(row.get("missed_crossings", 0) for c in curves.values()
                 for row in c["rows"])
    runs = sum(len(row["passed"]) for c in curves.values() for row in c["rows"])
    if missed:
        reading += "\n\n" + _fill(
            f"PedPy's `compute_n_t` left out {missed} walker(s) that crossed the line in "
            f"these {runs} runs (`pedpy_metrics.missed_crossings`): "
            f"{r.get('measured_with', 'PedPy')} does not count a step that ends less "
            "than 1e-5 m past the line, nor the next one, which starts beyond it (the "
            "runs record a frame after the last step, so no crossing lacks a frame "
            "after it); J and the passings above are PedPy's as it counts them.")
    return (f"PedPy's `compute_flow` over the same passings, 1/s (vs J, mean over the "
            f"seeds that did not clog):\n\n{hdr}\n{sep}\n" + "\n".join(lines)
            + reading + "\n")
