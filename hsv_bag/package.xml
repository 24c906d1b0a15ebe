<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hsv_bag</name>
  <version>0.1.0</version>
  <description>rosbag2-compatible MCAP bags in pure Python: writer, recovering reader, metadata.yaml, offered QoS, message definitions, simulation log time, CDR helpers. Knows nothing of what is recorded.</description>
  <maintainer email="hsv-sim@users.noreply.github.com">HSV simulator maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
