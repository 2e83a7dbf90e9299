<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sins_ukf_ros</name>
  <version>0.1.0</version>
  <description>
    Quaternion sigma-point (unscented) Kalman filter for a strapdown INS on a low-cost MEMS IMU
    (16 and 28 states, IMU readings as measurements), with a simulated ADIS16354, the Monte Carlo
    study it is built on, ROS 2 estimator and replay nodes, and bag tools.
  </description>
  <maintainer email="maintainers@sins-ukf.invalid">sins_ukf maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- /tf (publish_tf); every ROS 2 install has it, the PyPI wheels do not (sins_ukf_ros/tf.py). -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- launch/*.launch.py: `ros2 launch sins_ukf_ros ...` -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- The compiled filter step; without it the numpy step runs (slower). -->
  <exec_depend>python3-numba</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
