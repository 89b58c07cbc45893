<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <!-- The version of ros2/geometry2's tf2_msgs on Jazzy whose message definitions these are. -->
  <version>0.36.4</version>
  <description>
    The messages of tf2_msgs (TFMessage, TF2Error) built from their public definitions, for a
    ROS 2 Jazzy that comes from PyPI wheels, which do not ship tf2_msgs. Same definitions, so the
    same RIHS01 type hashes: on the wire it is the tf2_msgs of any Jazzy install.
  </description>
  <maintainer email="rins@example.org">rins developers</maintainer>
  <!-- Upstream's license: the definitions are Willow Garage's tf2_msgs (BSD-3-Clause). -->
  <license>BSD-3-Clause</license>
  <url type="repository">https://github.com/ros2/geometry2</url>
  <author>Eitan Marder-Eppstein</author>
  <author>Tully Foote</author>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
