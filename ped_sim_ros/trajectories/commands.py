"""What ``ped-sim export`` and ``ped-sim run --trajectories`` do, without argparse (the
arguments are cli/export.py's and cli/trajectories_arg.py's):

    ped-sim export RUN.mcap OUT.sqlite [--format jupedsim-sqlite|csv] [--scenario S]
    ped-sim run S [--headless] --trajectories OUT.sqlite [--trajectory-rate 10]

``export_recording`` is the export; ``check_run_output`` (before a run: refuse an
output that exists or cannot be written, or a rate out of bounds), ``recorder_for``
and ``write_headless`` (headless: frames straight from the core), and
``temporary_record_path`` and ``write_from_recording`` (ROS mode: the run's MCAP
recording exported) are the run's. Errors are ``TrajectoryError`` / ``ExportError``
with one-line messages; warnings (a recording cut short, a coarse walkable area) go
to stderr as one line each (``warnings_to_stderr``).
"""
from __future__ import annotations

import atexit
import contextlib
import math
import os
import sys
import tempfile
import warnings

from .table import TrajectoryError

#: Default frame rate of ``run --trajectories`` (frames/s): JuPedSim's default output
#: is every 4th step of 0.01 s (25 frames/s); 10 frames/s resolves walking (1.3 m/s:
#: 13 cm a frame) and keeps files small.
DEFAULT_RATE = 10.0
#: Highest ``--trajectory-rate`` (frames/s): the table's bound (table.MAX_FRAME_RATE).
MAX_RATE = 1000.0


@contextlib.contextmanager
def warnings_to_stderr():
    """Inside: warnings are collected; at the end each is printed as ``warning: ...``
    (one line, no source location), as the CLI reports."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            for w in caught:
                print(f"warning: {str(w.message).splitlines()[0]}", file=sys.stderr)


# --------------------------------------------------------------------------- export
def export_recording(file, out, fmt: str | None = None, scenario=None, every: int = 1,
                     start: float | None = None, end: float | None = None,
                     wrapped: bool = False, overwrite: bool = False) -> dict:
    """Write the pedestrians of the MCAP recording ``file`` to ``out`` (``fmt``, default
    from the suffix); ``scenario`` (a path or Scenario) gives the walkable area and the
    periodicity. The output is checked before the recording is read. Returns the
    summary (``summary``)."""
    from .mcap_source import read_mcap
    from .writers import check_output, output_format, write
    fmt = output_format(out, fmt)
    check_output(out, overwrite)           # before reading a long recording
    traj = read_mcap(file, scenario=_scenario(scenario), every=every, start=start,
                     end=end)
    path = write(traj, out, fmt, overwrite=overwrite, unwrap=not wrapped)
    return summary(traj, path)


def _scenario(sc):
    if sc is None or not isinstance(sc, (str, os.PathLike)):
        return sc
    from ped_sim_ros.scenario import ScenarioError, load_scenario
    try:
        return load_scenario(str(sc))
    except ScenarioError as e:
        raise TrajectoryError(str(e)) from None


def summary(traj, path) -> dict:
    out = {"out": str(path), "rows": len(traj), "frames": traj.n_frames,
           "walkers": int(len(traj.ids)), "frame_rate": traj.frame_rate,
           "t0": traj.t0, "periodic_x": traj.periodic_x}
    out.update({k: v for k, v in traj.notes.items()})
    return out


def summary_line(res: dict) -> str:
    return (f"wrote {res['out']}: {res['rows']} rows, {res['frames']} frames at "
            f"{res['frame_rate']:g}/s, {res['walkers']} walkers")


# --------------------------------------------------------------------------- run
def check_run_output(out, rate: float, overwrite: bool = False, record=None) -> None:
    """Before a run: ``out`` has a known format, can be written and is not the
    ``record`` file, ``rate`` is in (0, MAX_RATE] frames/s; else TrajectoryError /
    ExportError."""
    from .writers import check_output, output_format
    if record is not None and os.path.abspath(str(record)) == os.path.abspath(str(out)):
        raise TrajectoryError(f"--trajectories: {out}: expected another file than the "
                              "--record recording")
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and 0 < rate <= MAX_RATE):
        raise TrajectoryError(f"--trajectory-rate: expected a number in (0, {MAX_RATE:g}] "
                              f"frames/s, got {rate}")
    output_format(out)
    check_output(out, overwrite)


def recorder_for(run, rate: float):
    """Headless: a FrameRecorder attached to ``run`` (a ScenarioRun) taking a frame
    every round(1 / (rate dt)) steps (at least every step)."""
    from .headless import FrameRecorder, every_for
    return FrameRecorder(run, every=every_for(run.sim.params.dt, rate))


def write_headless(recorder, scenario, out, overwrite: bool = False) -> dict:
    """Headless: write what ``recorder`` collected; {"trajectories": path, ...}."""
    from .writers import write
    traj = recorder.trajectories(world=scenario.world,
                                 source=f"ped-sim run {scenario.name} (headless)")
    path = write(traj, out, overwrite=overwrite)
    return {"trajectories": str(path), "trajectory_rows": len(traj),
            "trajectory_rate": traj.frame_rate}


def temporary_record_path() -> str:
    """ROS mode without --record: a fresh temporary MCAP path (not created); removed
    by ``write_from_recording``, or at the latest when the process exits."""
    fd, tmp = tempfile.mkstemp(prefix="ped_sim_run_", suffix=".mcap")
    os.close(fd)
    os.unlink(tmp)       # the writer creates it
    atexit.register(_unlink_quietly, tmp)    # a run that fails leaves nothing behind
    return tmp


def _unlink_quietly(path: str) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)


def write_from_recording(record, scenario, out, rate: float, overwrite: bool = False,
                         temporary: bool = False) -> dict:
    """ROS mode: export the run's recording at about ``rate`` frames/s (every k-th
    recorded frame); a ``temporary`` recording is removed afterwards, whatever
    happens."""
    from .mcap_source import read_mcap
    from .writers import write
    try:
        traj = read_mcap(record, scenario=scenario, frame_rate=rate)
        path = write(traj, out, overwrite=overwrite)
    finally:
        if temporary and os.path.exists(record):
            os.unlink(record)
    return {"trajectories": str(path), "trajectory_rows": len(traj),
            "trajectory_rate": traj.frame_rate}
