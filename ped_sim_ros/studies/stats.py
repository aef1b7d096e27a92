"""Summaries over seeds, as the results report them."""
from __future__ import annotations

import numpy as np


def spread(xs) -> dict:
    """mean, sd, min, max and n of a list (NaNs and Nones dropped; all None if nothing
    is left)."""
    a = np.asarray([x for x in xs if x is not None and np.isfinite(x)], float)
    if not len(a):
        return {"mean": None, "sd": None, "min": None, "max": None, "n": 0}
    return {"mean": float(a.mean()), "sd": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
            "min": float(a.min()), "max": float(a.max()), "n": int(len(a))}
