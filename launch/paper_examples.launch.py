"""Both paper examples side by side: the ROV (Example 1) under /rov and the ship (Example 2) under /ship.

    ros2 launch marine_adaptive_control paper_examples.launch.py
    ros2 topic pub --once /rov/reference/speed std_msgs/msg/Float64 "{data: 1.2}"
    ros2 topic pub --once /ship/reference/heading std_msgs/msg/Float64 "{data: 1.2217}"   # compass 20°

Each example is ``adaptive_control.launch.py`` with its config (``config/rov_speed.yaml``,
``config/ship_heading.yaml`` from the package share) and namespace, in wall-clock time (two
simulated-time vehicles would both drive the global ``/clock``). Argument: ``reference`` (``true``
also starts each example's ``reference_publisher`` playing its set-point schedule; default false).
"""

from launch.actions import DeclareLaunchArgument, GroupAction, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription

PACKAGE = "marine_adaptive_control"
#: (example = config/<example>.yaml, namespace)
EXAMPLES = (("rov_speed", "rov"), ("ship_heading", "ship"))


def generate_launch_description():
    one = PathJoinSubstitution([FindPackageShare(PACKAGE), "launch", "adaptive_control.launch.py"])
    # Jazzy's IncludeLaunchDescription sets its arguments in the including scope: each include is
    # wrapped in a scoped GroupAction so one example's arguments do not leak into the next.
    return LaunchDescription([
        DeclareLaunchArgument("reference", default_value="false", choices=["true", "false"],
                              description="true: also start each example's reference_publisher "
                                          "(its set-point schedule)"),
    ] + [
        GroupAction([IncludeLaunchDescription(
            PythonLaunchDescriptionSource(one),
            launch_arguments={"example": example, "namespace": ns, "use_sim_time": "false",
                              "reference": LaunchConfiguration("reference")}.items())])
        for example, ns in EXAMPLES
    ])
