<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dp_analysis</name>
  <version>0.1.0</version>
  <description>Offline analysis without ROS: bag reading, metrics, replay, plots, animation, and the experiments and their reports.</description>
  <maintainer email="dev@dp-control.example.org">DP control developers</maintainer>
  <license>Apache-2.0</license>

  <!-- dp-paper, dp-identify and the methods comparison run dp-run (dp_bringup) as a subprocess. -->
  <exec_depend>dp_bringup</exec_depend>
  <exec_depend>dp_graph</exec_depend>
  <exec_depend>dp_core</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
