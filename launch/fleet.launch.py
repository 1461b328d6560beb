"""N fish in one world: a fish_sim and a motor_driver per fish, each in its namespace.

    ros2 launch ucika_ros fleet.launch.py                   # two fish, 1 m apart
    ros2 launch ucika_ros fleet.launch.py fish:=4 spacing:=0.6 profile:=physical

Fish k runs in the namespace ``fishk`` (topics ``/fishk/odom``, ``/fishk/motor_torque``,
``/fishk/tail_bias``, ...; frames ``fishk/odom`` -> ``fishk/base_link`` under ``world``);
fish1's fish_sim publishes the one /clock, the others follow it (docs/nodes.md, "Many fish
in one world"; ``ucika_ros.nodes.fleet`` gives every fish's parameters, as
``ucika run --fish N`` uses them). Arguments: ``fish`` (default 2), ``spacing`` (m along y,
default 1.0), ``params_file``, ``profile``, ``real_time_factor`` (fish1's pace, default 1),
``dds`` (as sim.launch.py).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import EnvironmentVariable, LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from ucika_ros.nodes.fleet import fleet

PACKAGE = "ucika_ros"


def _nodes(context):
    """Two nodes per fish, once ``fish`` and ``spacing`` are known."""
    config = context.launch_configurations
    specs = fleet(int(config["fish"]), float(config["spacing"]))
    params_file = config["params_file"]
    common = {}
    if config.get("profile", ""):
        common["profile"] = config["profile"]  # after the file: replaces its profile line
    nodes = []
    for spec in specs:
        sim = {**common, **spec.fish_sim_parameters()}
        if spec.clock_source:
            sim["real_time_factor"] = float(config["real_time_factor"])
        ns = {"namespace": spec.namespace, "package": PACKAGE, "output": "screen"}
        nodes.append(Node(executable="fish_sim", name="fish_sim", parameters=[params_file, sim], **ns))
        nodes.append(
            Node(executable="motor_driver", name="motor_driver", parameters=[params_file, common], **ns)
        )
    return nodes


def generate_launch_description():
    share = get_package_share_directory(PACKAGE)
    return LaunchDescription(
        [
            DeclareLaunchArgument("fish", default_value="2", description="how many fish (1..64)"),
            DeclareLaunchArgument("spacing", default_value="1.0", description="m between fish along y"),
            DeclareLaunchArgument(
                "params_file",
                default_value=os.path.join(share, "config", "ucika1.yaml"),
                description="ROS 2 params file shared by every node",
            ),
            DeclareLaunchArgument(
                "profile",
                default_value="",
                description="parameter profile of every node (paper, physical, calibrated); empty: the file's",
            ),
            DeclareLaunchArgument(
                "real_time_factor",
                default_value="1.0",
                description="sim seconds per wall second (fish1 paces all)",
            ),
            DeclareLaunchArgument(
                "dds",
                default_value=EnvironmentVariable("UCIKA_DDS", default_value=""),
                description="UCIKA_DDS for the nodes: '', 'loopback' or 'system'",
            ),
            SetEnvironmentVariable("UCIKA_DDS", LaunchConfiguration("dds")),
            OpaqueFunction(function=_nodes),
        ]
    )
