"""Both paper examples side by side: the ROV (Example 1) under /rov and the ship (Example 2) under /ship.

    ros2 launch marine_adaptive_control paper_examples.launch.py
    ros2 topic pub --once /rov/reference/speed std_msgs/msg/Float64 "{data: 1.2}"
    ros2 topic pub --once /ship/reference/heading std_msgs/msg/Float64 "{data: 1.2217}"   # compass 20°

Each example is adaptive_control.launch.py with its config and namespace.
"""

from launch import LaunchDescription
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import PathJoinSubstitution
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'marine_adaptive_control'
EXAMPLES = (('rov_speed', 'rov'), ('ship_heading', 'ship'))


def generate_launch_description():
    one = PathJoinSubstitution([FindPackageShare(PACKAGE), 'launch', 'adaptive_control.launch.py'])
    return LaunchDescription([
        IncludeLaunchDescription(PythonLaunchDescriptionSource(one),
                                 launch_arguments={'example': example, 'namespace': ns}.items())
        for example, ns in EXAMPLES
    ])
