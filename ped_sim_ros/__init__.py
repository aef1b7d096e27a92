"""ped_sim_ros: a ROS 2 crowd simulator with the social force model and trail formation.

``ped_sim_ros.core`` is the physics (numpy + numba, no ROS); ``ped_sim_ros.scenario``
reads scenario files and maps; ``ped_sim_ros.ros`` holds the rclpy adapters.
"""
__version__ = "0.1.0"
