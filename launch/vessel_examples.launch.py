"""Both 3-DOF vessel examples side by side: velocity mode under /vessel_velocity, position mode under /vessel_position.

    ros2 launch marine_adaptive_control vessel_examples.launch.py reference:=true
    ros2 topic pub --once /vessel_velocity/reference/speed std_msgs/msg/Float64 "{data: 0.5}"
    ros2 topic pub --once /vessel_velocity/reference/yaw_rate std_msgs/msg/Float64 "{data: 0.05}"

The surface vessel in surge, sway and yaw with four thrusters (p = 4 > n = 3): ``config/vessel_velocity.yaml``
(Theorem 1: surge speed and yaw rate set-points) and ``config/vessel_position.yaml`` (Theorem 2: north,
east and heading), each ``adaptive_control.launch.py`` with its config and namespace, in wall-clock time.
Arguments: ``reference`` (``true`` also starts each example's ``reference_publisher`` playing its set-point
schedule; default false) and ``setpoint_source`` (``topics``, default, or ``schedule``: each controller
runs its config's schedule itself). Position mode has a set-point topic for the heading only
(``reference/heading``), so with ``setpoint_source:=topics`` vessel_position holds its initial north/east
set-point; ``setpoint_source:=schedule`` gives it the config's full schedule. One vessel alone:
``ros2 launch marine_adaptive_control adaptive_control.launch.py example:=vessel_position``.
"""

from launch.actions import DeclareLaunchArgument, GroupAction, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription

PACKAGE = "marine_adaptive_control"
#: (example = config/<example>.yaml, namespace)
EXAMPLES = (("vessel_velocity", "vessel_velocity"), ("vessel_position", "vessel_position"))


def generate_launch_description():
    one = PathJoinSubstitution([FindPackageShare(PACKAGE), "launch", "adaptive_control.launch.py"])
    return LaunchDescription([
        DeclareLaunchArgument("reference", default_value="false", choices=["true", "false"],
                              description="true: also start each example's reference_publisher "
                                          "(its set-point schedule)"),
        DeclareLaunchArgument("setpoint_source", default_value="topics", choices=["topics", "schedule"],
                              description="topics: set-points from the reference topics; schedule: each "
                                          "controller runs its config's schedule itself (all DOFs)"),
    ] + [
        GroupAction([IncludeLaunchDescription(
            PythonLaunchDescriptionSource(one),
            launch_arguments={"example": example, "namespace": ns, "use_sim_time": "false",
                              "reference": LaunchConfiguration("reference"),
                              "setpoint_source": LaunchConfiguration("setpoint_source")}.items())])
        for example, ns in EXAMPLES
    ])
