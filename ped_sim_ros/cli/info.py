"""``ped-sim info FILE``: summarise an MCAP recording, like ``ros2 bag info``."""
from __future__ import annotations

from ped_sim_ros.ros.mcap.info import cmd_info


def add_arguments(p) -> None:
    p.add_argument("file")


def main(args) -> int:
    return cmd_info(args)
