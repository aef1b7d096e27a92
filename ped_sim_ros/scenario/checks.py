"""ScenarioError and the field checks that raise it, for every section's reader.

A ``Checker`` knows the file name; each check returns the value (a float, an int, a
mapping ...) or raises ScenarioError with the one line

    <file>: <field.path>: expected <what>, got <what was there>

Field paths use dots and [i] indices (``flows[1].rate``). ``spec`` and ``bounded``
turn the errors of core/spec.py's parsers and of scenario/limits.py's checks into the
same line under the field's path.
"""
from __future__ import annotations

import difflib
import math

import numpy as np

from ped_sim_ros.core.spec import SpecError, is_number, kind_of, show, show_number
from ped_sim_ros.scenario.limits import LimitError

#: Characters of an error message after the file name and field (a line of a terminal
#: or two; values in it are already cut by ``show``).
MESSAGE_LIMIT = 300


class ScenarioError(Exception):
    """A scenario that cannot be used. ``str`` is one line:
    ``<file>: <field.path>: <expected ...>, got <...>``."""

    def __init__(self, source: str, path: str, message: str):
        self.source = str(source)
        self.path = path
        if len(message) > MESSAGE_LIMIT:  # one readable line, whatever a value renders to
            message = message[:MESSAGE_LIMIT - 3] + "..."
        self.message = message
        super().__init__(f"{self.source}: {path}: {message}" if path
                         else f"{self.source}: {message}")



class Checker:
    """Validation helpers that know the file name; each failure is a ScenarioError."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, expected: str, got: str):
        raise ScenarioError(self.source, path, f"{expected}, got {got}")

    def mapping(self, value, path: str, allowed=None, required=()) -> dict:
        if value is None:
            value = {}
        if not isinstance(value, dict):
            self.fail(path or "(top level)", "expected a mapping of keys",
                      f"{kind_of(value)} {show(value)}")
        if allowed is not None:
            for k in value:
                if k not in allowed:
                    hint = difflib.get_close_matches(str(k), allowed, n=1)
                    hint = f" (did you mean {hint[0]!r}?)" if hint else ""
                    self.fail(_join(path, str(k)), f"expected one of the keys "
                              f"{', '.join(allowed)}", f"unknown key {show(k)}{hint}")
        for k in required:
            if k not in value:
                self.fail(_join(path, k), "expected a value (required)", "nothing")
        return value

    def number(self, value, path: str, lo=None, lo_open=False, hi=None) -> float:
        bound = ""
        if lo is not None:
            bound = f" {'>' if lo_open else '>='} {show_number(lo)}"
        if hi is not None:
            bound += f"{' and' if bound else ''} <= {show_number(hi)}"
        expected = f"expected a number{bound}"
        if not is_number(value):
            self.fail(path, expected, f"{kind_of(value)} {show(value)}")
        v = float(value)
        if not math.isfinite(v):
            self.fail(path, expected.replace("a number", "a finite number"), show(v))
        if lo is not None and (v < lo or (lo_open and v == lo)):
            self.fail(path, expected, show(value))
        if hi is not None and v > hi:
            self.fail(path, expected, show(value))
        return v

    def integer(self, value, path: str, lo: int = 0, hi: int | None = None) -> int:
        ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
        if isinstance(value, float) and math.isfinite(value) and value == int(value):
            ok = True
        expected = f"expected an integer >= {lo}" + (f" and <= {hi}" if hi is not None else "")
        if not ok:
            self.fail(path, expected, f"{kind_of(value)} {show(value)}")
        if int(value) < lo or (hi is not None and int(value) > hi):
            self.fail(path, expected, show(value))
        return int(value)

    def boolean(self, value, path: str) -> bool:
        if not isinstance(value, bool):
            self.fail(path, "expected true or false", f"{kind_of(value)} {show(value)}")
        return value

    def string(self, value, path: str, choices=None) -> str:
        if choices is not None:
            if not isinstance(value, str) or value not in choices:
                self.fail(path, f"expected one of {', '.join(choices)}", show(value))
            return value
        if not isinstance(value, str):
            self.fail(path, "expected a string", f"{kind_of(value)} {show(value)}")
        return value

    def spec(self, base: str, err: SpecError):
        """Re-raise a geometry SpecError under the field path ``base``."""
        raise ScenarioError(self.source, _join(base, err.field),
                            f"{err.expected}, got {err.got}") from None

    def bounded(self, check, *args):
        """Run a ``limits`` check; its LimitError becomes a ScenarioError."""
        try:
            return check(*args)
        except LimitError as e:
            raise ScenarioError(self.source, e.field, f"{e.expected}, got {e.got}") from None


def _join(path: str, key: str) -> str:
    if not key:
        return path
    if not path:
        return key
    return f"{path}{key}" if key.startswith("[") else f"{path}.{key}"

