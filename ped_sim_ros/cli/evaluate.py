"""``ped-sim evaluate RUN.mcap``: a robot's social-navigation metrics from a recording
(trajectories/socnav_eval.py), the same numbers its live ``<robot>/social_metrics``
gave."""
from __future__ import annotations

import json
import sys


def add_arguments(p) -> None:
    p.add_argument("file", help="an MCAP recording with <robot>/odom and pedestrians_cloud")
    p.add_argument("--robot", default=None, help="robot name (default: the only one)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--start", type=float, default=None, help="first sim time, s")
    p.add_argument("--end", type=float, default=None, help="last sim time, s")
    p.add_argument("--match-live", action="store_true",
                   help="the window of the last recorded social_metrics message")
    p.add_argument("--radius", type=float, default=None,
                   help="robot footprint radius, m (default: the recorded live settings, "
                        "else 0.3)")
    p.add_argument("--body-radius", type=float, default=None,
                   help="walker body radius, m (default: recorded, else 0.2)")
    p.add_argument("--goal", type=float, nargs=2, default=None, metavar=("X", "Y"))
    p.add_argument("--goal-radius", type=float, default=None)
    p.add_argument("--cloud-topic", default=None)


def main(args) -> int:
    from ped_sim_ros.trajectories.socnav_eval import evaluate, table
    from ped_sim_ros.trajectories.table import TrajectoryError
    try:
        res = evaluate(args.file, robot=args.robot, start=args.start, end=args.end,
                       match_live=args.match_live, radius=args.radius,
                       body_radius=args.body_radius, goal=args.goal,
                       goal_radius=args.goal_radius, cloud_topic=args.cloud_topic)
    except (TrajectoryError, ValueError) as e:
        print(f"ped-sim evaluate: {e}", file=sys.stderr)
        return 2
    print(json.dumps(res, indent=1) if args.json else table(res))
    return 0
