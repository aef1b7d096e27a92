"""The social force parameter sets the studies compare, and how a run reports its set.

The sets are the presets of ``core.params`` (``PRESETS``, the one source of their
values): [HM95], [HM95] with the ellipse step time of later implementations (0.4 s) and
the best single set found by the parameter search (``studies.param_search``,
docs/results.md "One parameter set"). Each is a dict of the fields a study varies; the
others stay at the package defaults.
"""
from __future__ import annotations

import math

from ped_sim_ros.core.params import PRESETS, SocialForceParams

#: The published values of the elliptical specification [HM95].
HM95 = PRESETS["hm95"]
#: [HM95] with a step time of 0.4 s (svenkreiss/socialforce, PySocialForce).
HM95_STEP04 = PRESETS["hm95_step04"]
#: [HM95] with a step time of 0.8 s, V0 = 2.5 m^2/s^2, c = 0.3 and R = 0.1 m. It passes
#: the lane, door, fundamental-diagram and bottleneck criteria (``studies.criteria``)
#: with 6 seeds; it does not give roundabouts (see crossing).
CALIBRATED = PRESETS["calibrated"]

#: The package defaults (``SocialForceParams()``) on the fields the presets name, and
#: the same with the other ellipse axis (Eq7; ``ellipse_axis``).
DEFAULT = {k: getattr(SocialForceParams(), k) for k in HM95}
OTHER_AXIS = "desired" if DEFAULT["ellipse_axis"] == "velocity" else "velocity"
DEFAULT_OTHER_AXIS = {**DEFAULT, "ellipse_axis": OTHER_AXIS}

PARAMETER_SETS = {"default": DEFAULT, f"default, ellipse_axis {OTHER_AXIS}": DEFAULT_OTHER_AXIS,
                  "HM95": HM95, "HM95, step_time 0.4 s": HM95_STEP04,
                  "calibrated": CALIBRATED}


def make_params(overrides: dict | None = None) -> SocialForceParams:
    """SocialForceParams: the package defaults with ``overrides``."""
    return SocialForceParams().replace(**(overrides or {}))


def params_summary(p: SocialForceParams) -> dict:
    """The model parameters that matter here (the others are at their defaults)."""
    keys = ("step_time", "V0", "sigma", "tau", "c", "phi_deg", "U0", "R", "cutoff", "dt",
            "noise", "ellipse_axis", "speed_mean", "speed_std")
    d = p.as_dict()
    return {k: d[k] for k in keys}


def set_name(p: SocialForceParams) -> str:
    """Name of the PARAMETER_SETS entry ``p`` equals on the study's fields, else ''."""
    d = p.as_dict()
    for name, s in PARAMETER_SETS.items():
        if all(d[k] == v if isinstance(v, str) else math.isclose(d[k], v)
               for k, v in s.items()):
            return name
    return ""


def variants(p: SocialForceParams) -> dict:
    """{name: params} of the default set and the default with the other ellipse axis,
    those of them that differ from ``p`` (each experiment shows the default's row and
    both axes beside its own set)."""
    out = {}
    for name in ("default", f"default, ellipse_axis {OTHER_AXIS}"):
        q = make_params(PARAMETER_SETS[name])
        if q != p:
            out[name] = q
    return out
