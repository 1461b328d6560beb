"""fish_sim + motor_driver with the package's parameter file, DDS kept on loopback.

    ros2 launch ucika_ros sim.launch.py
    ros2 launch ucika_ros sim.launch.py params_file:=/path/to/params.yaml motor_driver:=false

Arguments: ``params_file`` (default ``share/ucika_ros/config/ucika1.yaml``), ``motor_driver``
(start the motor driver, default true), ``namespace`` (default empty), ``use_sim_time``
(default false). ``FASTRTPS_DEFAULT_PROFILES_FILE`` is set to the package's loopback-only
profile unless the environment already sets one.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.substitutions import EnvironmentVariable, LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "ucika_ros"


def generate_launch_description():
    share = get_package_share_directory(PACKAGE)
    params_file = LaunchConfiguration("params_file")
    namespace = LaunchConfiguration("namespace")
    use_sim_time = LaunchConfiguration("use_sim_time")
    common = {
        "package": PACKAGE,
        "namespace": namespace,
        "output": "screen",
        "parameters": [params_file, {"use_sim_time": use_sim_time}],
    }
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "params_file",
                default_value=os.path.join(share, "config", "ucika1.yaml"),
                description="ROS 2 params file shared by the nodes",
            ),
            DeclareLaunchArgument(
                "motor_driver", default_value="true", description="start motor_driver"
            ),
            DeclareLaunchArgument("namespace", default_value="", description="node namespace"),
            DeclareLaunchArgument(
                "use_sim_time", default_value="false", description="nodes follow /clock"
            ),
            SetEnvironmentVariable(
                "FASTRTPS_DEFAULT_PROFILES_FILE",
                EnvironmentVariable(
                    "FASTRTPS_DEFAULT_PROFILES_FILE",
                    default_value=os.path.join(share, "config", "fastdds_loopback.xml"),
                ),
            ),
            Node(executable="fish_sim", name="fish_sim", **common),
            Node(
                executable="motor_driver",
                name="motor_driver",
                condition=IfCondition(LaunchConfiguration("motor_driver")),
                **common,
            ),
        ]
    )
