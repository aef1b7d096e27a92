<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ped_sim_ros</name>
  <version>0.1.0</version>
  <description>
    Crowd simulator for ROS 2: the social force model of pedestrian dynamics with its
    active walker extension of trail formation (Helbing, Molnar, Schweitzer), publishing
    pedestrians and the trail potential with stock interfaces only, recording to MCAP.
  </description>
  <maintainer email="ped-sim-ros@example.org">ped_sim_ros developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- setup.py install_requires, each with its rosdep key (rosdistro rosdep/python.yaml) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-shapely</exec_depend>
  <exec_depend>python3-setuptools</exec_depend>
  <!-- mcap and zstandard (recording and replay) have no rosdep key: a colcon user runs
       pip install "mcap>=1.6" zstandard
       (zstandard is also Debian's python3-zstandard); README, "colcon workspace". -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- the second MCAP reader of the tests; rosbags has no rosdep key (pip install rosbags) -->
  <test_depend>mcap-ros2-support</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
