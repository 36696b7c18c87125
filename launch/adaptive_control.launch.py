"""One vehicle: simulator + adaptive controller for one example, in one namespace.

    ros2 launch marine_adaptive_control adaptive_control.launch.py example:=rov_speed
    ros2 topic pub --once /rov_speed/reference/speed std_msgs/msg/Float64 "{data: 1.0}"

Arguments (``ros2 launch marine_adaptive_control adaptive_control.launch.py --show-args``):

* ``example``: one of the parameter files ``config/<example>.yaml`` installed with this package
  (rov_speed, ship_heading, vessel_velocity, vessel_position); default rov_speed.
* ``params_file``: the ROS 2 parameters file the nodes read; default the example's file in the
  package share, ``share/marine_adaptive_control/config/<example>.yaml``.
* ``namespace``: the vehicle's topics go under it; default the example's name.
* ``use_sim_time``: ``false`` (default) runs in wall-clock time (simulator at 50 Hz, controller at
  10 Hz); ``true`` runs in simulated time: the simulator steps in lockstep with the controller and
  publishes ``/clock``, every node follows it, the run goes as fast as the processes exchange
  messages and the launch shuts down when ``duration_s`` has been simulated. ``/clock`` is global:
  one simulated-time vehicle per ROS domain.
* ``reference``: ``true`` also starts ``reference_publisher``, which plays the config's set-point
  schedule on the reference topics; default false (publish set-points yourself).
* ``setpoint_source``: ``topics`` (default): the controller takes its set-points from the reference
  topics; ``schedule``: it runs the config's set-point schedule itself, on every DOF (the only way to
  give vessel_position its north/east set-points: they have no topic).
* ``controller_wait_subscribers``: simulated time only; the controller holds its first command until
  this many observers are matched on each of ``estimates``, ``controller_state``, ``wrench`` and ``u_c``
  (``record_example.launch.py`` sets 1 for its recorder, so the log starts at t = 0); default 0.
* ``simulator_wait_subscribers``: the same for the simulator's state topics (the controller not
  counted); ``record_example.launch.py`` sets 1, so the recorder has every sample from t = 0.

A thin wrapper over the ``simulator``, ``controller`` and ``reference_publisher`` executables: ``ros2 run``
with ``--params-file`` and ``-r __ns:=`` starts the same processes. Written for the Jazzy releases of
``launch`` / ``launch_ros`` (``test/test_launch.py`` walks and runs it).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction, RegisterEventHandler, Shutdown
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterFile, ParameterValue
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription

PACKAGE = "marine_adaptive_control"
BOOL_CHOICES = ["true", "false"]


def shipped_examples():
    """The names of the parameters files in the package share's config/ (``rov_speed``, ...)."""
    config = os.path.join(get_package_share_directory(PACKAGE), "config")
    return sorted(name[:-len(".yaml")] for name in os.listdir(config) if name.endswith(".yaml"))


def check_params_file(context):
    """Stop the launch with a clear message when ``params_file`` is not a file.

    (Node only warns about a missing parameters file and would start the node without it.)
    """
    path = LaunchConfiguration("params_file").perform(context)
    if not os.path.isfile(path):
        example = LaunchConfiguration("example").perform(context)
        raise RuntimeError(f"params_file {path!r} is not a file (example:={example})")
    return []


def generate_launch_description():
    examples = shipped_examples()
    example = LaunchConfiguration("example")
    use_sim_time = LaunchConfiguration("use_sim_time")
    sim_time = ParameterValue(use_sim_time, value_type=bool)
    # Jazzy's PathJoinSubstitution takes only strings and substitutions (no nested lists), so the
    # '.yaml' suffix is concatenated outside it: a list of substitutions is one string.
    default_params = [PathJoinSubstitution([FindPackageShare(PACKAGE), "config", example]), ".yaml"]
    params_file = ParameterFile(LaunchConfiguration("params_file"))
    namespace = LaunchConfiguration("namespace")

    simulator = Node(
        package=PACKAGE, executable="simulator", namespace=namespace, output="screen",
        parameters=[params_file, {"lockstep": sim_time, "exit_when_done": sim_time,
                                  "lockstep_wait_subscribers": ParameterValue(
                                      LaunchConfiguration("simulator_wait_subscribers"), value_type=int)}])
    return LaunchDescription([
        DeclareLaunchArgument("example", default_value="rov_speed", choices=examples,
                              description="the example: config/<example>.yaml of this package"),
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS 2 parameters file for the nodes; default: the example's "
                                          "config/<example>.yaml in the package share"),
        DeclareLaunchArgument("namespace", default_value=example,
                              description="namespace of the vehicle's nodes and topics; default: the example's name"),
        DeclareLaunchArgument("use_sim_time", default_value="false", choices=BOOL_CHOICES,
                              description="true: simulated time (the simulator steps in lockstep with the "
                                          "controller and publishes /clock; the launch ends after duration_s)"),
        DeclareLaunchArgument("reference", default_value="false", choices=BOOL_CHOICES,
                              description="true: also start reference_publisher (the config's set-point schedule)"),
        DeclareLaunchArgument("setpoint_source", default_value="topics", choices=["topics", "schedule"],
                              description="topics: set-points from the reference topics; schedule: the "
                                          "controller runs the config's schedule itself (all DOFs)"),
        DeclareLaunchArgument("controller_wait_subscribers", default_value="0",
                              description="simulated time: the controller holds its first command until this "
                                          "many observers are matched on each output "
                                          "(estimates, controller_state, wrench, u_c)"),
        DeclareLaunchArgument("simulator_wait_subscribers", default_value="0",
                              description="simulated time: the simulator holds its first sample until this "
                                          "many observers besides the controller are matched on each state "
                                          "topic (odom, accel or imu, joint_states, ground_truth)"),
        OpaqueFunction(function=check_params_file),
        simulator,
        Node(package=PACKAGE, executable="controller", namespace=namespace, output="screen",
             parameters=[params_file, {
                 "use_sim_time": sim_time, "lockstep": sim_time,
                 "setpoint_source": LaunchConfiguration("setpoint_source"),
                 "lockstep_wait_subscribers": ParameterValue(LaunchConfiguration("controller_wait_subscribers"),
                                                             value_type=int)}]),
        Node(package=PACKAGE, executable="reference_publisher", namespace=namespace, output="screen",
             parameters=[params_file, {"use_sim_time": sim_time}],
             condition=IfCondition(LaunchConfiguration("reference"))),
        # Simulated time: the simulator exits once duration_s is simulated; end the run with it.
        RegisterEventHandler(
            OnProcessExit(target_action=simulator,
                          on_exit=[Shutdown(reason="the simulated run is complete (duration_s)")]),
            condition=IfCondition(use_sim_time)),
    ])
