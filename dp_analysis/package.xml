<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dp_analysis</name>
  <version>0.1.0</version>
  <description>Offline analysis without ROS: bag reading, metrics, replay, plots, animation, and the experiments and their reports.</description>
  <maintainer email="dev@dp-control.example.org">DP control developers</maintainer>
  <license>Apache-2.0</license>

  <!-- The experiments that run the graph (dp-paper, the methods comparison, dp-identify with a
       vehicle file) start dp-run of dp_bringup as a process. dp_bringup depends on this package
       (it writes and summarises bags with it), so that run-time need is not declared here, which
       would make a cycle: build the two together, as the workspace does. -->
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
