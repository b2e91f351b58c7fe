<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>maddpg_nodes</name>
  <version>0.1.0</version>
  <description>
    The MADDPG node graph for the particle-world games, in Rust: the simulator, a policy
    node per agent and the trainer (ros2 run maddpg_nodes simulator|policy|trainer), with
    the parameter presets in share/maddpg_nodes/params.
  </description>
  <maintainer email="maddpg@example.invalid">maddpg-ros2</maintainer>
  <license>MIT</license>

  <!-- The nodes speak these types (they encode them in Rust, so nothing is linked);
       the tools that inspect the graph need them. -->
  <exec_depend>maddpg_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
