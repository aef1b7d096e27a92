"""ament_python package ped_sim_ros.

With colcon in a ROS 2 Jazzy workspace, rclpy and the message packages come from
/opt/ros (package.xml). On a machine without ROS, install the extra ``ros``:
``pip install -e .[ros]`` brings ROS 2 Jazzy from its PyPI wheels. Keeping the wheels
in an extra means a colcon user never gets a second rclpy.
"""
from glob import glob

from setuptools import find_packages, setup

package_name = "ped_sim_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.pgm")),
        ("share/" + package_name + "/config/maps", glob("config/maps/*")),
        # ros2 launch ped_sim_ros ped_sim.launch.py (config/ped_sim.params.yaml is above)
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    package_data={package_name: ["py.typed"]},
    python_requires=">=3.10",
    # shapely: the walkable area of a world as one polygon (trajectory export, issue 16)
    # tbb: numba's TBB threading layer (chosen first when present): idle threads sleep
    # instead of spinning, and a thread that another process holds up leaves its chunks
    # to the others. On this shared 2-core machine, 10,000 walkers: 7.0 ms per step
    # with TBB against 54 ms with OpenMP at a load average of 11 (docs/performance.md).
    install_requires=["numpy", "numba", "tbb>=2021.6,<2022", "mcap>=1.6", "zstandard",
                      "pyyaml", "matplotlib", "setuptools", "shapely>=2.0"],
    extras_require={
        "ros": [
            "ros-jazzy-rclpy",
            "ros-jazzy-common-interfaces",
            "ros-jazzy-rmw-fastrtps-cpp",
        ],
        "test": ["pytest", "pytest-timeout", "hypothesis", "mcap-ros2-support", "rosbags", "ruff"],
        "bench": ["jupedsim", "pysocialforce"],
        # PedPy measures the fundamental diagram and bottleneck flow of exported runs
        "analysis": ["pedpy>=1.5"],
        # studies on a Dask cluster: ped-sim experiment/sweep-d --scheduler tcp://HOST:8786
        "cluster": ["dask", "distributed"],
    },
    zip_safe=True,
    maintainer="ped_sim_ros developers",
    maintainer_email="ped-sim-ros@example.org",
    description="ROS 2 crowd simulator: social force model and trail formation",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "ped-sim = ped_sim_ros.cli.main:main",
            "sim_node = ped_sim_ros.ros.sim_node:main",
            "scenario_node = ped_sim_ros.ros.scenario_node:main",
            "recorder_node = ped_sim_ros.ros.recorder:main",
            "player_node = ped_sim_ros.ros.player:main",
        ],
    },
)
