"""Both nodes of ped_sim_ros, as a Nav2 bringup starts its own:

    ros2 launch ped_sim_ros ped_sim.launch.py scenario:=/path/lanes.yaml \
        namespace:=crowd use_sim_time:=true real_time_factor:=1.0 \
        params_file:=/path/my_ped_sim.params.yaml

* ``sim_node`` (node ``ped_sim``): its parameters from ``params_file`` (default: the
  installed ``config/ped_sim.params.yaml``, every parameter at its default), then
  ``use_sim_time`` and ``real_time_factor`` from the arguments. It is the source of
  ``/clock``, which stays absolute whatever the namespace.
* ``scenario_node`` (node ``scenario``): plays ``scenario`` into it (world, crowd,
  flows), with the same ``use_sim_time``. A scenario's ``ros:`` section is applied
  after start-up, so its ``real_time_factor`` (if it has one) wins over the argument.

Both stop cleanly on the SIGINT that ``ros2 launch`` sends at Ctrl-C.
test/test_launch.py parses this file and starts both nodes with exactly these
arguments.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = "ped_sim_ros"


def generate_launch_description():
    share = get_package_share_directory(PACKAGE)
    scenario = LaunchConfiguration("scenario")
    namespace = LaunchConfiguration("namespace")
    use_sim_time = ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)
    real_time_factor = ParameterValue(LaunchConfiguration("real_time_factor"),
                                      value_type=float)
    params_file = LaunchConfiguration("params_file")
    arguments = [
        DeclareLaunchArgument(
            "scenario", default_value=os.path.join(share, "config", "default.yaml"),
            description="scenario YAML (docs/scenario_format.md) the scenario node plays"),
        DeclareLaunchArgument(
            "namespace", default_value="",
            description="namespace of both nodes (/clock stays absolute)"),
        DeclareLaunchArgument(
            "use_sim_time", default_value="false",
            description="use_sim_time of both nodes (true in a Nav2 stack; the "
            "simulation steps the same either way)"),
        DeclareLaunchArgument(
            "real_time_factor", default_value="1.0",
            description="sim seconds per wall second; 0 = as fast as possible"),
        DeclareLaunchArgument(
            "params_file", default_value=os.path.join(share, "config", "ped_sim.params.yaml"),
            description="parameter file of sim_node (node key /**/ped_sim)"),
    ]
    sim = Node(
        package=PACKAGE, executable="sim_node", name="ped_sim", namespace=namespace,
        output="screen",
        parameters=[params_file, {"use_sim_time": use_sim_time,
                                  "real_time_factor": real_time_factor}])
    scenario_node = Node(
        package=PACKAGE, executable="scenario_node", name="scenario", namespace=namespace,
        output="screen",
        parameters=[{"scenario_file": scenario, "use_sim_time": use_sim_time}])
    return LaunchDescription(arguments + [sim, scenario_node])
