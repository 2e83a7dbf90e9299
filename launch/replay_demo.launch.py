"""The replay demo: the simulated ADIS16354 (the replay node) into the estimator::

    ros2 launch sins_ukf_ros replay_demo.launch.py

The estimator is estimator.launch.py's, with its arguments; the replay publishes ``imu/data`` (and
the truth on ``ground_truth/odometry``) in the same namespace, waits for the estimator's
subscription, and the launch ends when the replay has published its last message (the scenario's
60 s, or ``duration_s``).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription, Shutdown
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

PACKAGE = "sins_ukf_ros"


def generate_launch_description() -> LaunchDescription:
    share = FindPackageShare(PACKAGE)
    arguments = [
        DeclareLaunchArgument("params_file", description="the estimator's parameter file",
                              default_value=PathJoinSubstitution([share, "params", "estimator.yaml"])),
        DeclareLaunchArgument("replay_params_file", default_value=PathJoinSubstitution(
            [share, "params", "replay.yaml"]), description="the replay's parameter file"),
        DeclareLaunchArgument("namespace", default_value="", description="both nodes' namespace"),
        DeclareLaunchArgument("duration_s", default_value="0.0",
                              description="seconds of data to replay; 0: the scenario's whole length"),
        DeclareLaunchArgument("log_level", default_value="info", description="the estimator's log level"),
    ]
    estimator = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(PathJoinSubstitution([share, "launch", "estimator.launch.py"])),
        launch_arguments={name: LaunchConfiguration(name)
                          for name in ("params_file", "namespace", "log_level")}.items())
    replay = Node(
        package=PACKAGE, executable="replay", name="replay", namespace=LaunchConfiguration("namespace"),
        parameters=[LaunchConfiguration("replay_params_file"),
                    {"duration_s": ParameterValue(LaunchConfiguration("duration_s"), value_type=float)}],
        output="screen", on_exit=Shutdown(reason="the replay has published its data"))
    return LaunchDescription([*arguments, estimator, replay])
