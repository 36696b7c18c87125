"""One vehicle with its recorder: simulator + controller (+ reference schedule) and an MCAP log of the run.

    ros2 launch marine_adaptive_control record_example.launch.py example:=rov_speed output:=rov.mcap
    ros2 launch marine_adaptive_control record_example.launch.py use_sim_time:=true

``adaptive_control.launch.py`` (same ``example``, ``params_file``, ``namespace``, ``use_sim_time``,
``reference``, ``setpoint_source`` arguments; here ``reference`` defaults to true, so the log holds
the config's set-point changes) plus the ``recorder`` node in the same namespace, writing every topic
of the run into one ROS 2 MCAP file, ``output`` (default ``<example>_<UTC time>.mcap`` in the
directory ``ros2 launch`` was started from; written as ``<output>.part`` until the recorder stops;
an existing file is not overwritten). Stop with Ctrl-C: the recorder finishes and indexes the file.
With ``use_sim_time:=true`` the run is the main job's (``run_examples``) for one example: lockstep
simulated time, the controller waits for the recorder, and the launch ends by itself after
``duration_s``, leaving a finished file.
"""

import datetime
import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, GroupAction, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterFile, ParameterValue
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription

PACKAGE = "marine_adaptive_control"
#: Launch arguments passed on to adaptive_control.launch.py unchanged (declared there, with their descriptions).
VEHICLE_ARGUMENTS = ("example", "params_file", "namespace", "use_sim_time", "setpoint_source")


def shipped_examples():
    """The names of the parameters files in the package share's config/ (``rov_speed``, ...)."""
    config = os.path.join(get_package_share_directory(PACKAGE), "config")
    return sorted(name[:-len(".yaml")] for name in os.listdir(config) if name.endswith(".yaml"))


def generate_launch_description():
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%d_%H%M%S")
    share = FindPackageShare(PACKAGE)
    example = LaunchConfiguration("example")
    use_sim_time = ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)
    # Declared here too, so that --show-args lists them and the recorder can use them; the include
    # declares them again with the same defaults (the values set here win).
    arguments = [
        DeclareLaunchArgument("example", default_value="rov_speed", choices=shipped_examples(),
                              description="the example: config/<example>.yaml of this package"),
        DeclareLaunchArgument("params_file", default_value=[PathJoinSubstitution([share, "config", example]), ".yaml"],
                              description="ROS 2 parameters file for the nodes; default: the example's "
                                          "config/<example>.yaml in the package share"),
        DeclareLaunchArgument("namespace", default_value=example,
                              description="namespace of the vehicle's nodes and topics; default: the example's name"),
        DeclareLaunchArgument("use_sim_time", default_value="false", choices=["true", "false"],
                              description="true: simulated time (lockstep; the launch ends after duration_s "
                                          "with a finished file)"),
        DeclareLaunchArgument("reference", default_value="true", choices=["true", "false"],
                              description="true: also start reference_publisher (the config's set-point schedule)"),
        DeclareLaunchArgument("setpoint_source", default_value="topics", choices=["topics", "schedule"],
                              description="topics: set-points from the reference topics; schedule: the "
                                          "controller runs the config's schedule itself (all DOFs)"),
        DeclareLaunchArgument("output", default_value=[example, f"_{stamp}.mcap"],
                              description="MCAP file to write (relative: to the directory the launch was "
                                          "started from); default <example>_<UTC time>.mcap"),
    ]
    vehicle = PathJoinSubstitution([share, "launch", "adaptive_control.launch.py"])
    passed = {name: LaunchConfiguration(name) for name in VEHICLE_ARGUMENTS + ("reference",)}
    passed["controller_wait_subscribers"] = "1"    # lockstep: the first command waits for the recorder
    passed["simulator_wait_subscribers"] = "1"     # lockstep: and the first sample
    return LaunchDescription(arguments + [
        Node(package=PACKAGE, executable="recorder", namespace=LaunchConfiguration("namespace"), output="screen",
             parameters=[ParameterFile(LaunchConfiguration("params_file")), {
                 "output": LaunchConfiguration("output"),
                 "config_file": LaunchConfiguration("params_file"),
                 "use_sim_time": use_sim_time,
                 "lockstep": use_sim_time,
                 "setpoint_source": LaunchConfiguration("setpoint_source"),
             }]),
        GroupAction([IncludeLaunchDescription(PythonLaunchDescriptionSource(vehicle),
                                              launch_arguments=passed.items())]),
    ])
