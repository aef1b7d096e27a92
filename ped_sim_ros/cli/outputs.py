"""The files and directories a ``ped-sim`` command writes, checked before any work.

One rule for every output (``run --record/--picture``, ``experiment --out``,
``sweep-d --plot``, ``bench --plot``; ``export`` and ``run --trajectories`` apply the
same rule through ``trajectories.writers.check_output``, which this module reuses):

* an input of the command (its scenario, a map, an earlier JSON) is never written over,
  not even with ``--overwrite``;
* a file that exists is replaced only with ``--overwrite``; a directory given for a
  file is refused; the file's directory must exist and be writable;
* an output directory (``experiment --out DIR``) may be new (it is made with its
  parents under a writable directory) or empty; one that holds files is written into
  only with ``--overwrite``; a file given for it is refused.

Each check returns None, or the one line that the command prints before exiting with
status 2 (``flag path: why``).
"""
from __future__ import annotations

import os

from ped_sim_ros.trajectories.table import ExportError
from ped_sim_ros.trajectories.writers import check_output


def _real(path) -> str:
    return os.path.realpath(os.path.expanduser(str(path)))


def file_problem(flag: str, path, overwrite: bool, inputs=()) -> str | None:
    """Why ``path`` cannot be written as the output of ``flag`` (None: it can);
    ``inputs``: the paths the command reads."""
    if _real(path) in {_real(p) for p in inputs if p}:
        return f"{flag} {path}: that is an input of this command; refusing to write over it"
    try:
        check_output(path, overwrite)
    except ExportError as e:
        return f"{flag} {e}"
    return None


def dir_problem(flag: str, path, overwrite: bool) -> str | None:
    """Why files cannot be written into the directory ``path`` (None: they can). A
    directory that does not exist yet is made with its parents (the default
    ``out/experiments`` of a fresh clone), under the nearest existing one, which must
    be a writable directory."""
    real = _real(path)
    if os.path.isdir(real):
        if not os.access(real, os.W_OK | os.X_OK):
            return f"{flag} {path}: directory {path} is not writable"
        if os.listdir(real) and not overwrite:
            return (f"{flag} {path}: exists and holds files (--overwrite to write into it, "
                    "replacing the files of the same name)")
        return None
    base = real
    while not os.path.isdir(base):          # the nearest existing ancestor ('/' is one)
        if os.path.lexists(base):
            return f"{flag} {path}: {base} is a file; expected a directory"
        base = os.path.dirname(base)
    if not os.access(base, os.W_OK | os.X_OK):
        return f"{flag} {path}: directory {base} is not writable"
    return None


def first_problem(*problems: str | None) -> str | None:
    """The first of several checks that found something (None: all well)."""
    return next((p for p in problems if p), None)
