<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dp_console</name>
  <version>0.1.0</version>
  <description>The DP operator console: a web page (HTTP and WebSocket) on a live graph or a bag.</description>
  <maintainer email="dev@dp-control.example.org">DP control developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>dp_interfaces</exec_depend>
  <exec_depend>dp_graph</exec_depend>
  <exec_depend>dp_core</exec_depend>
  <exec_depend>dp_analysis</exec_depend>
  <exec_depend>python3-aiohttp</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
