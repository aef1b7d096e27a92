"""The results page's sections on trails: way systems of the active walker model
(``ped-sim experiment trails``) and the non-directed lattice model of Fig. 5
(``ped-sim experiment nondirected``), with the paper's own choice rule beside the
extensions."""
from __future__ import annotations

from ped_sim_ros.studies.page_format import image_link, num


def _trails_reading(r) -> str:
    out = []
    for sw in r["summary"]:
        lam = [x["lambda_mean"] for x in sw["rows"] if x.get("lambda_mean") is not None]
        if not lam:
            continue
        kind = trail_kind(sw)
        out.append(f"{sw['kind']}, {kind}: λ from {lam[0]:.2f} to {min(lam):.2f}")
    return ("Range of λ over each sweep: " + "; ".join(out) + ". With the paper's trail "
            "force (HMS94) the way system stays close to the direct one up to the "
            "largest q before the collapse; the direction coupling with `sideways: true` "
            "(ours, not in HKM97) carries it to the minimal one; HKM97's full gradient "
            "(`sideways: false`) turns walkers back towards trail maxima they have passed. "
            "Why, and where the collapse sets in: docs/trails.md.")


def trail_kind(sw) -> str:
    """The coupling of one trail sweep as the page names it (``sideways: true`` is ours)."""
    if sw["coupling"] == "force":
        return "trail force"
    if sw.get("sideways", True):   # (results before the flag was recorded: sideways)
        return "direction coupling, `sideways: true` [P, not in HKM97]"
    return "direction coupling as HKM97 (`sideways: false`)"


def md_trails(r, out):
    parts = []
    for sw in r["summary"]:
        key = sw["key"]
        lines = "\n".join(
            f"| {x.get(key, x.get('q')):g} | {num(x.get('lambda_mean'), 3)} "
            f"[{num(x.get('lambda_min'), 3)}, {num(x.get('lambda_max'), 3)}] | "
            f"{x['collapsed']}/{x['seeds']} | {num(x.get('contacts_per_walker_s'), 4)} |"
            for x in sw["rows"])
        label = ("paper's trail force (HMS94 V_tot), sweep of q [1/s]" if sw["coupling"] ==
                 "force" else f"{trail_kind(sw)}, sweep of kappa [m]")
        parts.append(f"{sw['kind']}, {label}:\n\n| {key} | λ mean [min, max] | collapsed | "
                     f"contact s per walker |\n|---|---|---|---|\n{lines}\n")
    imgs = "".join(image_link(r, out, k) for k in range(len(r.get("figures", []))))
    errs = ("\nPicture errors: " + "; ".join(r["picture_errors"]) + "\n") \
        if r.get("picture_errors") else ""
    return f"""## Trails (way systems)

`way_systems.sweep.q_sweep` on the way systems of config/triangle.yaml and square.yaml (a = 30 m,
0.1 walkers/s per ordered pair of entries, T = 400 s, footprint 1 m; all settings and
their reasons in docs/trails.md), {r['seeds']} seeds per value. The 1 m footprint is
wider than the repulsion's 0.3 m, so the paper's Q = −q V_int does not hold here; with
the paper's footprint neighbouring trails never reach each other before the crowd
collapses (docs/trails.md, the triangle with the paper's footprint). The direction
coupling's `sideways: true` keeps only the part of grad G_vis across a walker's own
direction: our variant [P], not in HKM97, whose full gradient is the last table. λ = (L − L_minimal) /
(L_direct − L_minimal) of the thresholded trail network: 1 = direct way system, 0 =
minimal (Steiner) one; "collapsed" = the crowd piled up to 3x its free-flow number.
Reference: {r['reference']}. Pictures: the direction coupling (`sideways: true`) at its
largest kappa, seed 1.

{imgs}
{chr(10).join(parts)}{errs}
{_trails_reading(r)}
"""


def md_nondirected(r, out):
    st = r["stats"]
    lines = "\n".join(
        f"| {d:.3g} | {x:.2f} | {st['top5_share']['mean'][i]:.3f} ± {st['top5_share']['sd'][i]:.3f} | "
        f"{st['coverage']['mean'][i]:.3f} |" for i, (d, x) in enumerate(zip(r["D"], r["D_over_Dcrit"])))
    c = r["control"]
    p = r["params"]
    n_bar = p["n_walkers"] / (p["size"][0] * p["size"][1])
    nqt = n_bar * p["q"] * p["T"] / p["gamma"]
    sat = p.get("saturation") or 0.0
    ref = (f"D_crit = n̄ q T / γ = {nqt:.3g} without saturation; with the saturation "
           f"V_max = {sat:g}, s = n̄ q T / V_max = {n_bar * p['q'] * p['T'] / sat:.3g}: "
           f"D_crit = n̄ q T / [γ (1 + s)²] = {r['d_crit_theory']:.3g}" if sat > 0 else
           f"D_crit = n̄ q T / γ = {r['d_crit_theory']:.3g}")
    return f"""## Non-directed trails (paper Fig. 5)

`nondirected.sweep_D` on config/nondirected.yaml: {p['n_walkers']} walkers on a
{p['size'][0]} x {p['size'][1]} triangular lattice, {p['steps']} steps, q = {p['q']:g},
T = {p['T']:g}, γ = {p['gamma']:g}, {r['n_seeds']} seeds; control without feedback.
This run uses three extensions of the paper (docs/nondirected.md): the Boltzmann
choice rule (`rule: {p.get('rule', 'boltzmann')}`), the saturation V_max
(`saturation: {sat:g}`; the paper's production is linear) and the periodic boundary
(`boundary: {p['boundary']}`). The paper's own rule is in the second table.
Reference: linear stability (docs/physics.md, "Non-directed trails"), {ref}; the
paper: "the density of trails increases with D, and above a critical value no distinct
trails".

{image_link(r, out)}
| D | D / D_crit | top-5 % share | coverage |
|---|---|---|---|
{lines}
| control | | {c['top5_share']['mean']:.3f} ± {c['top5_share']['sd']:.3f} | {c['coverage']['mean']:.3f} |

Measured D_crit (half-way crossing of the top-5 % share): {num(r['d_crit_measured'], 3)}
(ratio to theory {num(r['ratio_measured_theory'])}); from the fluctuations above D_crit:
{num(r.get('d_crit_fluctuation'), 3)} (ratio {num(r.get('ratio_fluctuation_theory'))}).
Details: docs/nondirected.md.
{_md_paper_rule(r.get('paper_rule'))}"""


def _md_paper_rule(pr) -> str:
    if not pr:
        return ""
    lines = "\n".join(
        f"| {row['p_random']:g} | {row['top5_share']['mean']:.3f} ± {row['top5_share']['sd']:.3f}"
        f" | {row['coverage']['mean']:.3f} | {row['n_segments']['mean']:.1f} |"
        for row in pr["rows"])
    c = pr["control"]
    return f"""
### The paper's rule (`rule: paper`)

The walkers step "towards the strongest marking, but, due to the fluctuations, with a
certain probability [...] make a random decision": with probability p_random a random
site of the view, else the most strongly marked one. Linear production (no saturation),
a lattice with edges (`boundary: reflecting`), the same walkers, lattice and steps,
{len(pr['seeds'])} seeds. The share of random steps plays the part of D.

| p_random | top-5 % share | coverage | trail segments |
|---|---|---|---|
{lines}
| control (no feedback) | {c['top5_share']['mean']:.3f} ± {c['top5_share']['sd']:.3f} | {c['coverage']['mean']:.3f} | {c['n_segments']['mean']:.1f} |
"""
