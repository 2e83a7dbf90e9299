"""The estimator alone, as a robot's bringup includes it::

    ros2 launch sins_ukf_ros estimator.launch.py params_file:=my_robot.yaml imu_topic:=/imu/data_raw

Every argument has a default (``ros2 launch sins_ukf_ros estimator.launch.py --show-args`` lists
them): the installed params/estimator.yaml, no namespace, the node's own topic names. The topic
arguments remap the node's relative names (``imu/data``, ``fix``, ``gnss/vel``, ``wheel/odometry``,
``odometry/filtered``), so a relative value is resolved in ``namespace`` and an absolute one is
taken as it is. Which aiding inputs are fused is the parameter file's business (``use_fix``, ...):
a remap alone subscribes to nothing.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

PACKAGE = "sins_ukf_ros"
TOPICS = (
    ("imu_topic", "imu/data", "sensor_msgs/Imu in"),
    ("fix_topic", "fix", "sensor_msgs/NavSatFix in (use_fix)"),
    ("gnss_vel_topic", "gnss/vel", "geometry_msgs/TwistWithCovarianceStamped in (use_gnss_velocity)"),
    ("wheel_odom_topic", "wheel/odometry", "nav_msgs/Odometry in (use_wheel_odometry)"),
    ("odom_topic", "odometry/filtered", "nav_msgs/Odometry out: the estimate"),
)
"""(argument, the node's topic it remaps, what flows on it)."""


def generate_launch_description() -> LaunchDescription:
    arguments = [
        DeclareLaunchArgument("params_file", default_value=PathJoinSubstitution(
            [FindPackageShare(PACKAGE), "params", "estimator.yaml"]),
            description="the estimator's parameter file (keys /** or the node's full name)"),
        DeclareLaunchArgument("namespace", default_value="", description="the node's namespace"),
        *(DeclareLaunchArgument(name, default_value=topic, description=f"{what}; default: the node's {topic}")
          for name, topic, what in TOPICS),
        DeclareLaunchArgument("use_sim_time", default_value="false", choices=["true", "false"],
                              description="stamp with /clock (a bag played with --clock)"),
        DeclareLaunchArgument("log_level", default_value="info", description="the node's log level",
                              choices=["debug", "info", "warn", "error", "fatal"]),
    ]
    estimator = Node(
        package=PACKAGE, executable="estimator", name="estimator", namespace=LaunchConfiguration("namespace"),
        # the file first: use_sim_time given here overrides one the file may set
        parameters=[LaunchConfiguration("params_file"),
                    {"use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)}],
        remappings=[(topic, LaunchConfiguration(name)) for name, topic, _ in TOPICS],
        ros_arguments=["--log-level", LaunchConfiguration("log_level")],
        output="screen")
    return LaunchDescription([*arguments, estimator])
