"""Test session set-up: DDS on loopback and a domain of our own, before rclpy loads."""
import os
import random

# Nothing a test starts may multicast onto the network (DESIGN.md, "Facts").
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# A per-session domain so that parallel runs on one machine do not see each other.
os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(10, 100)))
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
