"""Which parameter set reproduces which phenomenon: ``ped-sim experiment params``.

The named sets of ``studies.sets`` (the package default, the default with the other
ellipse axis, HM95, HM95 with the 0.4 s step time, the calibrated set of the first study)
are judged by ``studies.default_search.judge_many`` on every phenomenon with the full
criteria (lanes, door at 1 m and 3 m, roundabouts, Weidmann to 2 /m^2, bottleneck range,
linearity and no clogging, head-on pair, walls). The search that chose the default
(``python -m ped_sim_ros.studies.default_search``, 1-2 cores for about an hour) is not
rerun here: its summary, ``default_search.json`` in the output directory, is read and
shown.
"""
from __future__ import annotations

import json
import os

from ped_sim_ros.studies.default_search import (BN_CHECK, FD_CHECK, HEAD_ON_MAX_S,
                                                PHENOMENA, judge_many)
from ped_sim_ros.studies.criteria import (BN_RANGE, DOOR_MAX_Z, DOOR_MIN_PASSINGS,
                                          DOOR_MIN_REVERSALS, FD_MAX_ERR, LANES_MIN_PHI,
                                          LANES_MIN_Y, ROUND_MIN_RATIO)
from ped_sim_ros.studies.executor import Executor
from ped_sim_ros.studies.sets import PARAMETER_SETS

#: File of the search's summary in the output directory (written by default_search).
SEARCH_SUMMARY = "default_search.json"


def criteria() -> dict:
    return {"lanes": f"Y >= {LANES_MIN_Y} and Phi >= {LANES_MIN_PHI} (mean 60-180 s)",
            "door": f"1 m door: passings >= {DOOR_MIN_PASSINGS}, reversals >= "
                    f"{DOOR_MIN_REVERSALS}, runs-test z <= {DOOR_MAX_Z}; 3 m door: z > "
                    f"{DOOR_MAX_Z} (means over seeds)",
            "roundabout": f"tau_Omega / dwell >= {ROUND_MIN_RATIO} (mean)",
            "weidmann": f"|v/v_W - 1| <= {FD_MAX_ERR:.0%} at "
                        f"{', '.join(f'{r:g}' for r in FD_CHECK)} /m^2",
            "bottleneck": f"J/b in [{BN_RANGE[0]}, {BN_RANGE[1]}] /(m s) at 1.2 and 2 m, "
                          f"J linear in b over {', '.join(f'{w:g}' for w in BN_CHECK)} m "
                          "(R^2 >= 0.95), no seed clogged at 1 m",
            "head_on": f"two walkers meeting exactly head-on pass within {HEAD_ON_MAX_S:g} s",
            "walls": "no walker outside the rooms or through the partition (door scene)"}


def exp_params(seeds: int = 4, out: str | None = None,
               executor: Executor | None = None) -> dict:
    """The named parameter sets against every criterion; the search's summary."""
    names = list(PARAMETER_SETS)
    cards = judge_many([PARAMETER_SETS[n] for n in names], tuple(range(1, seeds + 1)),
                       600.0, executor, "params")
    for n, c in zip(names, cards):
        c["label"] = n
    search = None
    if out and os.path.isfile(os.path.join(out, SEARCH_SUMMARY)):
        with open(os.path.join(out, SEARCH_SUMMARY), encoding="utf-8") as fh:
            search = json.load(fh)
    return {"name": "params", "seeds": seeds, "cards": cards, "phenomena": list(PHENOMENA),
            "criteria": criteria(), "search": search, "figures": []}
