"""Simulator + adaptive controller for one example, in one namespace.

    ros2 launch marine_adaptive_control adaptive_control.launch.py example:=rov_speed namespace:=rov
    ros2 topic pub --once /rov/reference/speed std_msgs/msg/Float64 "{data: 1.0}"

Arguments: ``example`` (a file ``config/<example>.yaml`` of this package: rov_speed, ship_heading,
vessel_velocity, vessel_position), ``namespace`` (the vehicle's topics go under it), ``use_sim_time``.
A thin wrapper over the ``simulator`` and ``controller`` executables (``ros2 run`` starts the same).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'marine_adaptive_control'


def generate_launch_description():
    example = LaunchConfiguration('example')
    namespace = LaunchConfiguration('namespace')
    use_sim_time = ParameterValue(LaunchConfiguration('use_sim_time'), value_type=bool)
    params_file = PathJoinSubstitution([FindPackageShare(PACKAGE), 'config', [example, '.yaml']])
    return LaunchDescription([
        DeclareLaunchArgument('example', default_value='rov_speed',
                              description='config/<example>.yaml: rov_speed, ship_heading, vessel_velocity, '
                                          'vessel_position'),
        DeclareLaunchArgument('namespace', default_value='rov', description='namespace of the vehicle'),
        DeclareLaunchArgument('use_sim_time', default_value='false', description='follow /clock'),
        Node(package=PACKAGE, executable='simulator', namespace=namespace, output='screen',
             parameters=[params_file, {'use_sim_time': use_sim_time}]),
        Node(package=PACKAGE, executable='controller', namespace=namespace, output='screen',
             parameters=[params_file, {'use_sim_time': use_sim_time}]),
    ])
