<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>interval_planner</name>
  <version>0.1.0</version>
  <description>Interval Bellman planner: wind-optimal trajectory intervals under forecast uncertainty.</description>
  <maintainer email="dev@interval-trajectories.org">Interval trajectories team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>wind_ingest</exec_depend>
  <exec_depend>grey_quant</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pyproj</exec_depend>
  <exec_depend>python3-simplekml</exec_depend>
  <exec_depend>python3-shapely</exec_depend>
  <exec_depend>msgs_json</exec_depend>
  <exec_depend>ros_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
