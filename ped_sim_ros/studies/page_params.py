"""The results page's section on the parameter sets (``ped-sim experiment params``) and
the search that chose the default (``studies.default_search``): which set reproduces
which phenomenon, how many sets were tried and how, and, worded from the measurements,
why the phenomena the default misses fail with it."""
from __future__ import annotations

import math

LABELS = {"lanes": "lanes", "door": "door", "roundabout": "roundabouts",
          "weidmann": "Weidmann", "bottleneck": "bottleneck", "head_on": "head-on",
          "walls": "walls"}


def _g(x, nd=2):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{x:.{nd}f}"


def _set_text(ov: dict) -> str:
    keys = ("step_time", "V0", "sigma", "tau", "c", "R", "ellipse_axis", "noise")
    return ", ".join(f"{k} {ov[k]:g}" if not isinstance(ov[k], str) else f"{k} {ov[k]}"
                     for k in keys if k in ov)


def card_row(label: str, c: dict, phen) -> str:
    m = c["measures"]
    flags = " | ".join("**ok**" if c["ok"][k] else "–" for k in phen)
    fd = " ".join(f"{100 * e:+.0f}" for e in m["fd_rel_err"])
    bn = " / ".join(_g(v) for v in m["bn_specific"].values())
    ho = ", ".join("no" if t is None else f"{t:.1f} s" for t in m["head_on_passed_s"])
    return (f"| {label} | {c['score']} | {flags} | {m['Y']:.2f} / {m['Phi']:.2f} | "
            f"{m['z_1m']:+.1f} / {m['z_3m']:+.1f} | {_g(m['crossing_ratio'])} | {fd} | "
            f"{bn} | {ho} |")


def header(phen) -> str:
    cols = " | ".join(LABELS[k] for k in phen)
    return (f"| set | met | {cols} | Y / Φ | z 1 m / 3 m | τ/dwell | speed error % at "
            "0.5, 1, 1.5, 2 /m² | J/b at 1, 1.2, 2 m | head-on passes |\n"
            + "|---" * (len(phen) + 9) + "|")


def latest_cards(search: dict) -> list:
    """One card per distinct set: its judgement in the latest stage that judged it (the
    confirmation re-judges a few sets with more seeds)."""
    by = {}
    for st in search["stages"]:
        for c in st["cards"]:
            by[tuple(sorted((k, str(v)) for k, v in c["overrides"].items()))] = c
    return list(by.values())


def why_not(search: dict, phen) -> list[str]:
    """For each phenomenon the chosen set misses: how the tried sets that reproduce it
    do on the others (measured), so the conflict is stated, not assumed."""
    chosen = search["chosen"]
    cards = latest_cards(search)
    out = []
    for k in phen:
        if chosen["ok"][k]:
            continue
        with_k = [c for c in cards if c["ok"][k]]
        if not with_k:
            out.append(f"- **{LABELS[k]}**: none of the {len(cards)} judged sets passes it.")
            continue
        best = max(with_k, key=lambda c: c["score"])
        lost = [LABELS[j] for j in phen if chosen["ok"][j] and not best["ok"][j]]
        fd = max(abs(e) for e in best["measures"]["fd_rel_err"])
        both = [c for c in with_k if c["ok"]["weidmann"]] if k != "weidmann" else []
        st = sorted({c["overrides"]["step_time"] for c in with_k})
        fd_best = min(max(abs(e) for e in c["measures"]["fd_rel_err"]) for c in with_k)
        text = (f"- **{LABELS[k]}**: {len(with_k)} of the {len(cards)} judged sets pass "
                f"it, all with step times {', '.join(f'{x:g}' for x in st)} s; the best of "
                f"them ({_set_text(best['overrides'])}) meets {best['score']} criteria "
                f"and loses {', '.join(lost) or 'nothing the default has'} (its largest "
                f"speed error against Weidmann: {100 * fd:.0f} %).")
        if k != "weidmann":
            text += (f" {len(both)} of them also keep Weidmann's speeds within "
                     f"{100 * 0.2:.0f} %; the smallest largest error among them is "
                     f"{100 * fd_best:.0f} %: short ellipses let dense crowds walk almost "
                     "at their desired speed, long ones stop the rotation in the crossing "
                     f"(the default in the search: τ/dwell {chosen['measures']['crossing_ratio']:.2f}).")
        out.append(text)
    return out


def md_search(search: dict | None, phen) -> str:
    if not search:
        return ("The search's summary (`default_search.json` in the output directory) is "
                "missing: run `python -m ped_sim_ros.studies.default_search` (module "
                "docstring).")
    lines = [f"**How the default was found** ({len(latest_cards(search))} distinct "
             f"parameter sets in {search['n_sets']} judgements, "
             "`python -m ped_sim_ros.studies.default_search`, run with `nice` on 2 shared "
             "cores):", ""]
    for st in search["stages"]:
        lines.append(f"- {st['stage']}: {st['n_sets']} sets, {st['seeds']} seed(s) each, "
                     f"crossing {st['crossing_s']:g} s, {st['wall_s'] / 60:.0f} min of wall "
                     "time;")
    lines += ["", "Screen: step time 0.4, 0.6, 0.8, 1.2, 2 s × ellipse axis × noise 0, "
              "0.1, 0.3 at the HM95 repulsion and at the calibrated one (V0 2.5, c 0.3, "
              "R 0.1); refinement: one parameter at a time (V0, σ, c, R, τ, noise, step "
              "time ± 0.2 s) and V0 × σ around the best screened sets; confirmation: the "
              "best few with more seeds and the full 600 s crossing.", ""]
    last = search["stages"][-1]
    lines += [f"Best sets of the last stage ({last['stage']}):", "", header(phen)]
    for c in last["cards"][:8]:
        lines.append(card_row(_set_text(c["overrides"]), c, phen))
    ch = search["chosen"]
    lines += ["", f"**Chosen default**: {_set_text(ch['overrides'])} — meets {ch['score']} "
              f"of {len(phen)}."]
    miss = why_not(search, phen)
    if miss:
        lines += ["", "What the default misses, and why (from the judged sets):", ""] + miss
    return "\n".join(lines)


def md_params(r, out) -> str:
    phen = r["phenomena"]
    rows = "\n".join(card_row(c["label"], c, phen) for c in r["cards"])
    crit = "\n".join(f"- {LABELS[k]}: {v}" for k, v in r["criteria"].items())
    return f"""## One parameter set

Every named set is judged on every phenomenon ({r['seeds']} seeds each; the scenes of
the sections above, shorter statistics; `studies.default_search.judge_many`). Criteria:
{crit}

{header(phen)}
{rows}

{md_search(r.get('search'), phen)}
"""
