"""ROS parameters of a node, declared from tables and from the model dataclasses.

The model's parameters are the dataclasses of the core (``core.params``,
``core.lattice_params.LatticeParams``): each field becomes the parameter ``prefix.field`` with
the field's default, a description built from its metadata (unit, symbol, source,
choices) and, where the metadata gives one, its range, which rclpy enforces before the
node sees a change. A node's own parameters are a table of :class:`Declared` rows.

:class:`Parameters` declares both, reads them (``p("name")``), builds a dataclass back
from ``prefix.*`` (with the changes being made), lets the node set parameters of its
own without its change callback seeing them, and turns that callback's exceptions into
refusals: a ValueError or TypeError is the caller's (its text is the reason), anything
else ours (logged with its traceback).
"""
from __future__ import annotations

import traceback
from dataclasses import dataclass, fields

import numpy as np
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.parameter import Parameter

#: The default of a string-array parameter that starts empty (rclpy cannot type []).
STRING_ARRAY = Parameter.Type.STRING_ARRAY

#: Descriptions of dataclass fields that carry no metadata of their own.
FIELD_DOCS = {"enabled": "trail formation on: walkers leave footprints Q_a (prod) that "
                         "decay with T (diffgl) and feel the force -grad V_tr; source "
                         "[HMS94]"}


@dataclass(frozen=True)
class Declared:
    """One of a node's own parameters; ``lo``/``hi``: its range (integer for an int
    default)."""

    name: str
    default: object
    description: str
    lo: float | None = None
    hi: float | None = None
    read_only: bool = False


def range_descriptor(description: str, lo=None, hi=None, read_only=False,
                     integer=False) -> ParameterDescriptor:
    d = ParameterDescriptor(description=description, read_only=read_only)
    if lo is not None or hi is not None:
        lo = -1e300 if lo is None else lo
        hi = 1e300 if hi is None else hi
        if integer:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                         to_value=float(hi), step=0.0)]
    return d


def field_descriptor(f) -> ParameterDescriptor:
    """A dataclass field (core.params style metadata) as a ROS parameter descriptor."""
    m = f.metadata
    text = m.get("doc", "") or FIELD_DOCS.get(f.name, f.name)
    unit = m.get("unit", "")
    if unit:
        text += f" [{unit}]"
    if m.get("symbol"):
        text += f"; symbol {m['symbol']}"
    if m.get("source"):
        text += f"; source {m['source']}"
    if m.get("lo_open"):
        text += f"; must be > {m['lo']}"
    if "choices" in m:
        text += "; one of " + ", ".join(map(str, m["choices"]))
    if "ilo" in m:
        return range_descriptor(text, m["ilo"], m["ihi"], integer=True)
    if "lo" in m and m["lo"] is not None and f.type in ("int", int):
        return range_descriptor(text, m["lo"], m["hi"], integer=True)
    if "lo" in m and m["lo"] is not None:
        return range_descriptor(text, m["lo"], m["hi"])
    return ParameterDescriptor(description=text)


def ros_value(v, f=None):
    """A dataclass value as a ROS parameter value (tuples -> lists, numpy -> python;
    an int value of a float field -> float, so the parameter is typed double)."""
    if f is not None and f.type in ("float", float) and isinstance(v, int) \
            and not isinstance(v, bool):
        return float(v)
    if isinstance(v, (tuple, list)):
        return [int(x) if isinstance(x, (int, np.integer)) and not isinstance(x, bool)
                else float(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def as_parameters(obj, prefix: str) -> list[Parameter]:
    """The parameters ``prefix.field`` that set a node's dataclass to ``obj``."""
    return [Parameter(f"{prefix}.{f.name}", value=ros_value(getattr(obj, f.name), f))
            for f in fields(obj)]


def touches(changes: dict, prefix: str) -> bool:
    """Does a change set any parameter ``prefix...``?"""
    return any(k.startswith(prefix) for k in changes)


class Parameters:
    """The parameters of ``node``: its own (``table``) and ``prefix.*`` for each
    ``(prefix, dataclass)`` of ``models``, declared in that order."""

    def __init__(self, node, table, models):
        self.node = node
        self._quiet = False
        #: changes the node's callback refused (rclpy's own range checks not counted)
        self.refused = 0
        for row in table:
            if row.default is STRING_ARRAY:
                self._declare_strings(row.name, row.description)
                continue
            integer = isinstance(row.default, int) and not isinstance(row.default, bool)
            node.declare_parameter(row.name, row.default, range_descriptor(
                row.description, row.lo, row.hi, row.read_only, integer))
        for prefix, cls in models:
            for f in fields(cls):
                node.declare_parameter(f"{prefix}.{f.name}", ros_value(f.default, f),
                                       field_descriptor(f))

    def _declare_strings(self, name: str, description: str) -> None:
        """A string-array parameter that may be empty (rclpy cannot infer [] as strings)."""
        node = self.node
        node.declare_parameter(name, Parameter.Type.STRING_ARRAY,
                               ParameterDescriptor(description=description))
        if not node.has_parameter(name) or node.get_parameter_or(
                name, Parameter(name, Parameter.Type.NOT_SET)).type_ != Parameter.Type.STRING_ARRAY:
            self.set_quietly([Parameter(name, Parameter.Type.STRING_ARRAY, [])])

    def __call__(self, name: str, changes: dict | None = None):
        """The value of ``name``: from ``changes`` (a change being made) if it is there."""
        if changes and name in changes:
            return changes[name]
        return self.node.get_parameter(name).value

    def collect(self, cls, prefix: str, changes: dict | None = None):
        """The dataclass ``cls`` from the parameters ``prefix.*`` (+ pending changes);
        its own checks raise ValueError."""
        kw = {}
        for f in fields(cls):
            v = self(f"{prefix}.{f.name}", changes)
            kw[f.name] = tuple(v) if isinstance(f.default, tuple) else v
        return cls(**kw)

    def set_quietly(self, params: list[Parameter]) -> None:
        """Set parameters that follow the node's state (its change callback lets them
        through)."""
        self._quiet = True
        try:
            self.node.set_parameters(params)
        finally:
            self._quiet = False

    def on_change(self, apply) -> None:
        """Call ``apply({name: value})`` for every parameter change from outside; the
        change is accepted if it returns, refused (nothing set) if it raises."""
        def callback(params) -> SetParametersResult:
            if self._quiet:
                return SetParametersResult(successful=True)
            try:
                apply({q.name: q.value for q in params})
            except (ValueError, TypeError) as e:
                self.refused += 1
                reason = str(e)
                self.node.get_logger().warning(f"parameter change refused: {reason}")
                return SetParametersResult(successful=False, reason=reason)
            except Exception as e:
                self.refused += 1
                reason = f"internal error: {type(e).__name__}: {e}"
                self.node.get_logger().error(f"parameter change refused: {reason}\n"
                                             + traceback.format_exc())
                return SetParametersResult(successful=False, reason=reason)
            return SetParametersResult(successful=True)
        self.node.add_on_set_parameters_callback(callback)
