"""A scenario named on the command line: a path, or the name of a bundled one."""
from __future__ import annotations

import os

from ped_sim_ros.scenario import ScenarioError, bundled, load_scenario


def load_scenario_arg(path: str | None):
    """(Scenario, None), or (None, the one-line error). ``path`` None: the bundled
    config/default.yaml; a bare name ("lanes", "lanes.yaml") that is no file: the
    bundled scenario of that name."""
    if path is None:
        path = bundled("default")
    elif not os.path.exists(path) and os.path.sep not in path:
        try:
            path = bundled(path[:-5] if path.endswith(".yaml") else path)
        except FileNotFoundError:
            pass
    try:
        return load_scenario(path), None
    except ScenarioError as e:
        return None, str(e)
