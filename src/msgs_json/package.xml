<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>msgs_json</name>
  <version>0.1.0</version>
  <description>Message contracts of the pipeline: JSON documents in std_msgs/String with JSON Schemas.</description>
  <maintainer email="dev@interval-trajectories.org">Interval trajectories team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>python3-jsonschema-rs</exec_depend>
  <exec_depend>python3-orjson</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-nacl</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
