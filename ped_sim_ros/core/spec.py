"""Errors and parsing shared by every reader of a specification.

Scenario files (``scenario.load``), Nav2 map files (``maps``), areas
(``geometry.Area``) and the ROS requests (``ros.services``) read their numbers, points
and YAML here, so a value is checked once and its error reads the same everywhere.

A bad value raises ``SpecError`` (a ValueError) whose text is ``field: expected ...,
got ...``, the format of ``core.params``; a reader that knows the file prefixes it with
the file and the field path (``scenario.ScenarioError``, ``maps.MapError``).
"""
from __future__ import annotations

import math
import re

import numpy as np
import yaml

from .render import show  # noqa: F401 (bounded renderer of values in messages)


def kind_of(value) -> str:
    """Name of a value's YAML type for messages: 'a list', 'a string', ..."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, np.integer)):
        return "an integer"
    if isinstance(value, (float, np.floating)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return "a list"
    return type(value).__name__


class SpecError(ValueError):
    """A bad specification: ``field: expected ..., got ...`` (field may be empty)."""

    def __init__(self, field: str, expected: str, got: str):
        self.field = field
        self.expected = expected
        self.got = got
        head = f"{field}: " if field else ""
        super().__init__(f"{head}{expected}, got {got}")


def show_number(x: float) -> str:
    """A number for messages: ``2`` for 2.0, else its repr (``0.25``)."""
    return str(int(x)) if float(x) == int(x) else repr(float(x))


def is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def parse_numbers(value, n: int | None, field: str, names: str) -> list[float]:
    """A list of ``n`` finite numbers (any length if n is None), else SpecError.
    ``names`` shows the expected shape, e.g. ``[x0, y0, x1, y1]``."""
    what = f"{n} numbers {names}" if n is not None else f"numbers {names}"
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise SpecError(field, f"expected {what}", f"{kind_of(value)} {show(value)}")
    value = list(value)
    if n is not None and len(value) != n:
        raise SpecError(field, f"expected {what}", f"{len(value)} values {show(value)}")
    if not all(is_number(v) for v in value):
        raise SpecError(field, f"expected {what}", show(value))
    out = [float(v) for v in value]
    if not all(math.isfinite(v) for v in out):
        raise SpecError(field, f"expected finite {what}", show(value))
    return out


def parse_points(value, field: str, min_points: int, what: str) -> np.ndarray:
    """A list of [x, y] pairs (at least ``min_points``) as a float (k, 2) array."""
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) < min_points:
        n = len(value) if isinstance(value, (list, tuple, np.ndarray)) else None
        got = (f"{kind_of(value)} {show(value)}" if n is None
               else f"{n} point{'' if n == 1 else 's'} {show(value)}")
        raise SpecError(field, f"expected {what}", got)
    pts = []
    for i, p in enumerate(value):
        pts.append(parse_numbers(p, 2, f"{field}[{i}]" if field else f"[{i}]", "[x, y]"))
    return np.asarray(pts, dtype=np.float64).reshape(-1, 2)


class Yaml12Loader(yaml.SafeLoader):
    """A SafeLoader that also reads YAML 1.2 floats without a dot, such as ``1e-05``.

    PyYAML follows YAML 1.1, where ``1e-05`` is a string; yaml-cpp (map_server) and
    most writers treat it as a number, so a file written elsewhere must load."""


Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))
