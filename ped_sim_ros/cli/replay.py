"""``ped-sim replay FILE|BAG_DIR``: republish an MCAP recording with its timing and /clock
(in log-time order; the wait before playing: ros/player.py, README "Recording and
replay")."""
from __future__ import annotations

from ped_sim_ros.ros.player import cmd_replay


def add_arguments(p) -> None:
    p.add_argument("file")
    p.add_argument("--rate", type=float, default=1.0, help="playback rate factor")
    p.add_argument("--loop", action="store_true")
    p.add_argument("--topics", nargs="*", default=None, help="only these topics")
    p.add_argument("--start", type=float, default=0.0, help="skip the first S seconds")
    p.add_argument("--delay", type=float, default=None, metavar="S",
                   help="wait at least S seconds for DDS discovery before playing, then "
                        "until every subscription seen is matched (default 1.0)")
    p.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                   help="also wait until N subscriber nodes subscribe to played topics "
                        "(for nodes started before or after the player)")
    p.add_argument("--wait-timeout", type=float, default=None, metavar="S",
                   help="play anyway after S seconds of waiting (default 30)")


def main(args) -> int:
    return cmd_replay(args)
