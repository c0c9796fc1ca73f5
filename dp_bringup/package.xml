<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dp_bringup</name>
  <version>0.1.0</version>
  <description>Starting and supervising a DP graph: dp-run, warm spares, the recorder, dp-status, the marker visualizer and dp-replay --republish.</description>
  <maintainer email="dev@dp-control.example.org">DP control developers</maintainer>
  <license>Apache-2.0</license>

  <!-- dp_sim and dp_control: dp-run starts their nodes as processes and imports nothing from them. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>dp_interfaces</exec_depend>
  <exec_depend>dp_graph</exec_depend>
  <exec_depend>dp_core</exec_depend>
  <exec_depend>dp_analysis</exec_depend>
  <exec_depend>dp_sim</exec_depend>
  <exec_depend>dp_control</exec_depend>
  <exec_depend>python3-rich</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
