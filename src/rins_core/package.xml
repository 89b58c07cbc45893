<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rins_core</name>
  <version>0.1.0</version>
  <description>Pure math library of rins: rotations, WGS-84 Earth, turntable kinematics, IMU truth and error model, strapdown navigation, error analysis. No ROS imports.</description>
  <maintainer email="rins@example.org">rins developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numba</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
