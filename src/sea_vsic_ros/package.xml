<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sea_vsic_ros</name>
  <version>0.1.0</version>
  <description>VSIC controller, virtual-environment reference generator, EtherCAT bridge, and the ROS-free numerical core (filters, controllers, passivity analysis) for a series elastic actuator.</description>
  <maintainer email="sea-vsic@example.org">sea_vsic developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- launch/*.launch.py. They also start sea_plant_sim (plant_sim) and, with record:=true,
       sea_experiments (bag_recorder); those two exec_depend on this package, so naming
       them here would make a dependency cycle: install the three together. -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
