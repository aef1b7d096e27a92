"""The results of ``ped-sim experiment all`` as JSON (``results.json`` beside the page):
plain types, NaN as null, without the per-sample time series."""
from __future__ import annotations

import json
import os

import numpy as np

#: per-sample series of the experiments' results (lists under these keys are dropped)
SERIES_KEYS = {"t", "Y", "Phi", "v_along", "Omega", "count", "n_total", "chi_ew", "chi_ns",
               "times", "signs", "per_seed_series"}


def strip_series(results: dict) -> dict:
    """The results without per-sample time series (keeps results.json small)."""
    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items()
                    if not (k in SERIES_KEYS and isinstance(v, list))}
        if isinstance(x, list):
            return [strip(v) for v in x]
        return x
    return strip(results)


def jsonable(x):
    """``x`` with numpy scalars as Python ones, tuples as lists, non-finite floats as None."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not np.isfinite(x) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    return x


def write_results(results: dict, out: str) -> str:
    """``out``/results.json of the results (without series); returns its path."""
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, "results.json")
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(jsonable(strip_series(results)), fh, indent=1)
    return path
