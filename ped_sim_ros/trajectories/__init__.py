"""Trajectories out of the simulator, for PedPy, JuPedSim and spreadsheets (issue 16).

    from ped_sim_ros.trajectories import read_mcap, FrameRecorder, write
    traj = read_mcap("run.mcap", scenario="config/default.yaml")
    write(traj, "run.sqlite")                    # JuPedSim SQLite, PedPy reads it
    write(traj, "run.csv")

Modules: ``table`` (the ``Trajectories`` table, unwrapping of periodic corridors),
``geometry`` (the walkable area of a world as a polygon with holes), ``writers``
(JuPedSim SQLite v2 and CSV), ``mcap_source`` (our MCAP recordings, no rclpy),
``headless`` (frames of a core run), ``pedpy_metrics`` (fundamental diagram and
bottleneck flow with PedPy: the optional extra ``analysis``), ``commands`` (what
``ped-sim export`` and ``run --trajectories`` do; their arguments are in cli/). No ROS
import anywhere here.
"""
from .headless import FrameRecorder
from .mcap_source import read_mcap
from .table import ExportError, Polygon, Trajectories, TrajectoryError, unwrap_x
from .writers import check_output, read_csv, write, write_csv, write_jupedsim_sqlite

__all__ = ["ExportError", "FrameRecorder", "Polygon", "Trajectories", "TrajectoryError",
           "check_output", "read_csv", "read_mcap", "unwrap_x", "write", "write_csv",
           "write_jupedsim_sqlite"]
