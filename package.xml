<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>marine_adaptive_control</name>
  <!-- Keep equal to __version__ in marine_adaptive_control/__init__.py (test/test_packaging.py checks). -->
  <version>0.1.0</version>
  <description>
    Cascaded adaptive control of ocean vehicles with significant actuator dynamics
    (Fossen and Fjellstad): estimates vehicle parameters and actuator time constants.
  </description>
  <maintainer email="maintainer@example.com">marine_adaptive_control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <!-- the launch files (a full ROS 2 install; not on PyPI) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!--
    Also needed at run time: the Python packages mcap and mcap-ros2-support (MCAP reading and writing).
    They are not rosdep keys in every distribution, so they are not declared here: scripts/dev.sh
    pip-installs them (pinned in requirements.txt) in both PyPI mode and system-ROS mode.
  -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
