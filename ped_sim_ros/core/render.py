"""Short one-line renderings of values for error messages, bounded in time and length.

``show(value)`` is what every ``expected ..., got ...`` message prints. The value may
come from a hostile file: a YAML alias bomb is a list whose expansion has 10^12 items
while the data in memory holds a few hundred objects (each alias is the same Python
object), and a list nested 2,000 levels deep makes a naive recursive ``repr`` raise
RecursionError. So the renderer stops

* after ``limit`` characters (the text is cut with ``...``),
* below ``depth`` levels of nesting (deeper collections print as ``[...]``/``{...}``),
* after ``items`` elements of one collection (``, ...`` stands for the rest),

and never visits more than about ``limit`` values, so one call costs microseconds
whatever the value (test/test_hostile.py measures it on an alias bomb). Pure Python,
no imports from the rest of the package.
"""
from __future__ import annotations

import math

#: Characters of one rendering (longer text ends in "...").
SHOW_LIMIT = 60
#: Nesting levels rendered; deeper lists and mappings print as [...] / {...}.
SHOW_DEPTH = 4
#: Elements of one list or mapping rendered before ", ...".
SHOW_ITEMS = 12


class _Full(Exception):
    """Raised inside the renderer when the output reached its limit."""


def _scalar(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return repr(float(value))
    if isinstance(value, int):
        # int -> str is quadratic and refused above 4300 digits (Python >= 3.11)
        if value.bit_length() > 256:
            sign = "-" if value < 0 else ""
            return f"{sign}<an integer of about {int(value.bit_length() * 0.30103)} digits>"
        return repr(value)
    if isinstance(value, (str, bytes)):
        text = value[:SHOW_LIMIT * 4]
        out = repr(text)
        return out if len(text) == len(value) else out[:-1] + "...'"
    return None


def show(value, limit: int = SHOW_LIMIT, depth: int = SHOW_DEPTH) -> str:
    """Short YAML-like rendering of a value for error messages (one line, at most
    ``limit`` characters, ``depth`` nesting levels; see the module docstring)."""
    parts: list[str] = []
    size = [0]
    cap = max(int(limit), 4)

    def put(text: str) -> None:
        parts.append(text)
        size[0] += len(text)
        if size[0] > cap:
            raise _Full

    def walk(v, level: int) -> None:
        s = _scalar(v)
        if s is not None:
            put(s)
            return
        if hasattr(v, "tolist") and hasattr(v, "ndim"):     # numpy array or scalar
            if getattr(v, "size", 0) > SHOW_ITEMS ** 2:
                v = v.ravel()[:SHOW_ITEMS]
            v = v.tolist()
            s = _scalar(v)
            if s is not None:
                put(s)
                return
        if isinstance(v, dict):
            if level >= depth:
                put("{...}")
                return
            put("{")
            for i, (k, x) in enumerate(v.items()):
                if i:
                    put(", ")
                if i >= SHOW_ITEMS:
                    put("...")
                    break
                if isinstance(k, str):   # keys print bare, as in YAML
                    put(k[:cap + 1])
                else:
                    walk(k, level + 1)
                put(": ")
                walk(x, level + 1)
            put("}")
            return
        if isinstance(v, (list, tuple)):
            if level >= depth:
                put("[...]")
                return
            put("[")
            for i, x in enumerate(v):
                if i:
                    put(", ")
                if i >= SHOW_ITEMS:
                    put("...")
                    break
                walk(x, level + 1)
            put("]")
            return
        text = repr(v) if type(v).__repr__ is not object.__repr__ else type(v).__name__
        put(text[:cap + 1])

    try:
        walk(value, 0)
    except _Full:
        pass
    except Exception:  # a value whose repr fails: name its type, never fail the message
        parts = [f"<{type(value).__name__}>"]
    text = " ".join("".join(parts).split())
    return text if len(text) <= cap else text[: cap - 3] + "..."
