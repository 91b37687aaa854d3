<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sac_eo_sim_bridge</name>
  <version>0.1.0</version>
  <description>MuJoCo / dm_control simulation bridge for the SAC-EO learner: publishes env spec, observations and transitions, applies actions; records expert demonstrations as rosbag2 MCAP bags.</description>
  <maintainer email="maintainers@sac-eo.invalid">SAC-EO maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sac_eo_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
