<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hsv_bringup</name>
  <version>0.1.0</version>
  <description>Bringup for the HSV simulator: launch file, parameter files and the hsv command line (trim, tune, simulate, up, step, bags).</description>
  <maintainer email="hsv-sim@users.noreply.github.com">HSV simulator maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hsv_bag</exec_depend>
  <exec_depend>hsv_sim</exec_depend>
  <exec_depend>hsv_controller</exec_depend>
  <exec_depend>gm_tuner</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <!-- hsv_foxglove: the Foxglove SDK, from PyPI (pinned in requirements.txt). -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
