"""What ``ped-sim check`` and ``ped-sim run`` verify beyond the file itself.

``check_cli(scenario, args)``: the command-line overrides (``--duration``, ``--seed``)
within ``limits``, and the estimated peak memory of the run within the budget
(``--memory-budget``, else $PED_SIM_MEMORY_BUDGET, else 4 GiB). Returns the lattice
steps that ``--duration`` asks for (model active_walker) and an error line or None.

``one_line(exc, args)``: the line printed for an error that escaped every check
(MemoryError, ValueError, RecursionError): ``<file>: <Type>: <first line of the
message>``, cut to one terminal line. Set PED_SIM_TRACEBACK=1 to get the traceback.
"""
from __future__ import annotations

from ped_sim_ros.scenario import limits

#: Characters of the one-line report of an escaped error.
LINE_LIMIT = 300
#: Help of the --memory-budget option of ``run`` and ``check``.
MEMORY_HELP = ("refuse scenarios whose estimated peak memory exceeds SIZE, e.g. 8GiB "
               "(default: $PED_SIM_MEMORY_BUDGET, else 4GiB; docs/limits.md)")


def _source(scenario, args) -> str:
    return str(getattr(scenario, "path", None) or getattr(args, "scenario", None) or "scenario")


def check_cli(scenario, args) -> tuple[int | None, str | None]:
    src = _source(scenario, args)
    try:
        steps = limits.check_overrides(scenario, getattr(args, "duration", None),
                                       getattr(args, "seed", None))
        budget = getattr(args, "memory_budget", None)
        try:
            limits.memory_budget(budget)
        except ValueError as e:
            return None, f"--memory-budget: {e}".replace("memory budget: ", "")
        limits.check_resources(scenario, getattr(args, "duration", None), budget,
                               picture=bool(getattr(args, "picture", None)),
                               ros=not getattr(args, "headless", False))
    except limits.LimitError as e:
        return None, f"{src}: {e}"
    return steps, None


def one_line(exc: BaseException, args) -> str:
    """``<input>: <Type>: <message>`` on one line (see the module docstring)."""
    src = getattr(args, "scenario", None) or getattr(args, "file", None) or "ped-sim"
    if isinstance(exc, MemoryError):
        what = (f"out of memory ({exc})" if str(exc) else "out of memory") + \
            " (the scenario needs more memory than this process may use; see docs/limits.md)"
    elif isinstance(exc, RecursionError):
        what = "nested too deeply (RecursionError)"
    else:
        text = str(exc).strip().splitlines()
        what = f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")
    line = " ".join(f"{src}: {what}".split())
    return line if len(line) <= LINE_LIMIT else line[:LINE_LIMIT - 3] + "..."
