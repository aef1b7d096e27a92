"""``--trajectories OUT`` for ``ped-sim run``: the run's trajectories as JuPedSim SQLite
or CSV beside (or instead of) the MCAP recording (``trajectories.commands``)."""
from __future__ import annotations

from ped_sim_ros.trajectories.commands import DEFAULT_RATE, MAX_RATE


def add_trajectory_arguments(p) -> None:
    p.add_argument("--trajectories", default=None, metavar="OUT",
                   help="also write the trajectories (.sqlite: JuPedSim's format, PedPy "
                        "reads it; .csv)")
    p.add_argument("--trajectory-rate", type=float, default=DEFAULT_RATE, metavar="HZ",
                   help=f"frames per second written, in (0, {MAX_RATE:g}] (default "
                        f"{DEFAULT_RATE:g}; headless: rounded to whole steps; ROS: every "
                        "k-th published frame)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing --record, --picture or --trajectories output")
