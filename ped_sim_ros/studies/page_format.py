"""Formatting shared by the results page's sections (``studies.page``,
``studies.page_trails``): numbers, mean ± sd summaries, figure links, parameter lines."""
from __future__ import annotations

import math
import os


def num(x, nd=2, pct=False):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    if pct:
        return f"{100 * x:+.0f} %"
    return f"{x:.{nd}f}"


def mean_sd(d, nd=2):
    """'mean ± sd [min, max]' of a metrics summary."""
    if not d or d.get("mean") is None:
        return "–"
    return f"{d['mean']:.{nd}f} ± {d['sd']:.{nd}f} [{d['min']:.{nd}f}, {d['max']:.{nd}f}]"


def yes(b):
    return "**yes**" if b else "no"


def image_link(res, out, k=0):
    figs = [f for f in res.get("figures", []) if f]
    if len(figs) <= k:
        return ""
    rel = os.path.join(os.path.basename(os.path.normpath(out)), os.path.basename(figs[k])) \
        if out else figs[k]
    return f"![{res['name']}]({rel})\n"


def params_line(p: dict, name: str = "") -> str:
    s = ", ".join(f"{k} {v:g}" for k, v in p.items() if k in
                  ("step_time", "V0", "sigma", "tau", "c", "U0", "R"))
    return f"{name + ': ' if name else ''}{s} (dt {p['dt']:g} s, cutoff {p['cutoff']:g} m)"


def verdict(v: dict) -> str:
    return "; ".join(f"{k}: {yes(b)}" for k, b in v.items())
