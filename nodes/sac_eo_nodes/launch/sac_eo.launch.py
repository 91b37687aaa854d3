"""The SAC-EO suite on one host: a MuJoCo bridge, the learner with a params file, and optionally
bag_replay publishing an expert bag on /expert/state.

    ros2 launch sac_eo_nodes sac_eo.launch.py task:=walker-walk num_envs:=4 \
        params_file:=/path/to/learner.yaml expert_bag:=/path/to/expert_bag

The bridge and bag_replay have plain command lines (no --ros-args), so they are started as
processes found in their packages; the learner is a ROS node that reads its parameters from
params_file (every parameter is documented in share/sac_eo_nodes/params/learner.yaml).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node
from launch_ros.substitutions import ExecutableInPackage


def generate_launch_description():
    params_dir = os.path.join(get_package_share_directory("sac_eo_nodes"), "params")
    arg = LaunchConfiguration
    expert_bag_given = PythonExpression(["'", arg("expert_bag"), "' != ''"])
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "params_file",
                default_value=os.path.join(params_dir, "quickstart.yaml"),
                description="learner parameters (see params/learner.yaml for every one)",
            ),
            DeclareLaunchArgument(
                "task", default_value="point_mass-easy", description="dm_control task"
            ),
            DeclareLaunchArgument(
                "num_envs", default_value="1", description="environments in the bridge"
            ),
            DeclareLaunchArgument(
                "seed", default_value="0", description="bridge base seed"
            ),
            DeclareLaunchArgument(
                "first_env_id",
                default_value="0",
                description="first env id of this bridge",
            ),
            DeclareLaunchArgument(
                "interface",
                default_value="127.0.0.1",
                description="the bridge's DDS interface address (127.0.0.1: this host only)",
            ),
            DeclareLaunchArgument(
                "expert_bag",
                default_value="",
                description="rosbag2 bag with /expert/state to replay (empty: no replay)",
            ),
            DeclareLaunchArgument(
                "replay_rate",
                default_value="1.0",
                description="bag_replay speed factor",
            ),
            ExecuteProcess(
                name="bridge",
                cmd=[
                    ExecutableInPackage(
                        executable="bridge", package="sac_eo_sim_bridge"
                    ),
                    "--task",
                    arg("task"),
                    "--num-envs",
                    arg("num_envs"),
                    "--seed",
                    arg("seed"),
                    "--first-env-id",
                    arg("first_env_id"),
                    "--interface",
                    arg("interface"),
                ],
                output="screen",
            ),
            Node(
                package="sac_eo_nodes",
                executable="learner",
                name="learner",
                # With expert_bag the params file must say expert_topic: true (quickstart does).
                parameters=[arg("params_file")],
                output="screen",
                # A checkpoint is written on SIGINT: give it time.
                sigterm_timeout="30",
            ),
            ExecuteProcess(
                name="bag_replay",
                cmd=[
                    ExecutableInPackage(
                        executable="bag_replay", package="sac_eo_nodes"
                    ),
                    arg("expert_bag"),
                    "--topics",
                    "/expert/state",
                    "--rate",
                    arg("replay_rate"),
                    "--wait-for-subscribers",
                ],
                condition=IfCondition(expert_bag_given),
                output="screen",
            ),
        ]
    )
