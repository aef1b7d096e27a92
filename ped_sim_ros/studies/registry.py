"""The experiments by name (``ped-sim experiment NAME``), in the order of the results
page, and how one is run and timed."""
from __future__ import annotations

import time

from ped_sim_ros.studies.bottleneck import exp_bottleneck
from ped_sim_ros.studies.crossing import exp_crossing
from ped_sim_ros.studies.door import exp_door
from ped_sim_ros.studies.executor import Executor
from ped_sim_ros.studies.fundamental import exp_fundamental
from ped_sim_ros.studies.lanes import exp_lanes
from ped_sim_ros.studies.nondirected import exp_nondirected
from ped_sim_ros.studies.param_search import exp_params
from ped_sim_ros.studies.trails import exp_trails

#: name -> exp_NAME(seeds=..., out=..., executor=...) -> JSON-able dict with "name"
#: and "figures"; the page's order.
EXPERIMENTS = {"lanes": exp_lanes, "door": exp_door, "crossing": exp_crossing,
               "fundamental": exp_fundamental, "bottleneck": exp_bottleneck,
               "params": exp_params, "trails": exp_trails, "nondirected": exp_nondirected}
ORDER = tuple(EXPERIMENTS)
#: The experiments that measure with PedPy (the optional extra ``analysis``): the
#: fundamental diagram, the bottleneck and the parameter study that runs both.
NEEDS_PEDPY = ("fundamental", "bottleneck", "params")


def run_experiment(name: str, seeds: int | None = None, out: str | None = None,
                   executor: Executor | None = None) -> dict:
    """Run experiment ``name`` (its default seeds unless ``seeds``), figures into
    ``out``; the result gets its wall time ``wall_s``."""
    if name not in EXPERIMENTS:
        raise ValueError(f"experiment: expected one of {', '.join(ORDER)} or all, "
                         f"got {name!r}")
    fn = EXPERIMENTS[name]
    t0 = time.perf_counter()
    kw = {"seeds": seeds} if seeds else {}
    res = fn(out=out, executor=executor, **kw)
    res["wall_s"] = round(time.perf_counter() - t0, 1)
    return res
