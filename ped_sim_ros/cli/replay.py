"""``ped-sim replay FILE``: republish an MCAP recording with its timing and /clock."""
from __future__ import annotations

from ped_sim_ros.ros.player import cmd_replay


def add_arguments(p) -> None:
    p.add_argument("file")
    p.add_argument("--rate", type=float, default=1.0, help="playback rate factor")
    p.add_argument("--loop", action="store_true")
    p.add_argument("--topics", nargs="*", default=None, help="only these topics")
    p.add_argument("--start", type=float, default=0.0, help="skip the first S seconds")
    p.add_argument("--delay", type=float, default=0.5,
                   help="seconds to wait after creating publishers (discovery)")
    p.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                   help="wait until N subscribers matched each topic before playing")


def main(args) -> int:
    return cmd_replay(args)
