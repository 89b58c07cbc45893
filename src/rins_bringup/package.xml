<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rins_bringup</name>
  <version>0.1.0</version>
  <description>The rins command line: batch runs, analyzer, launcher, recorder, replay and launch files.</description>
  <maintainer email="rins@example.org">rins developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rins_core</exec_depend>
  <exec_depend>rins_ros</exec_depend>
  <exec_depend>rins_turntable</exec_depend>
  <exec_depend>rins_imu_sim</exec_depend>
  <exec_depend>rins_nav</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- From pip, without rosdep keys: rosbags, backports.zstd (Python < 3.14), dask,
       distributed, pyarrow (see requirements.txt for the pinned versions). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
