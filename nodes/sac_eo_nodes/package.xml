<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <!-- cargo-ament-build installs under the Cargo package name (lib/<name>, share/<name>,
       the ament index marker), colcon names the package after this file: the two must match. -->
  <name>sac_eo_nodes</name>
  <version>0.1.0</version>
  <description>SAC-EO learner and tools as ROS 2 nodes in Rust (ros2-client on RustDDS, no rcl): learner, bag_replay, topic, wire_peer, dds_bench; a launch file and example parameter files.</description>
  <maintainer email="maintainers@sac-eo.invalid">SAC-EO maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- The binaries speak DDS themselves and carry their own copy of the sac_eo_msgs types, so
       building needs nothing from ROS. What runs them does: -->
  <exec_depend>sac_eo_sim_bridge</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
