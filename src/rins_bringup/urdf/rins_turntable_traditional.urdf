<?xml version="1.0"?>
<robot name="rins_turntable_traditional">
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
  <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
  <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>
  <material name="white"><color rgba="0.95 0.95 0.95 1"/></material>
  <link name="base_link"></link>
  <link name="turntable_base"><visual><origin xyz="0 0 -0.12" rpy="0 0 0"/><geometry><box size="0.40 0.40 0.02"/></geometry><material name="grey"/></visual></link>
  <link name="outer_gimbal"><visual><origin xyz="0 0 -0.09" rpy="0 0 0"/><geometry><box size="0.30 0.30 0.02"/></geometry><material name="blue"/></visual></link>
  <link name="inner_gimbal"><visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.02 0.22 0.22"/></geometry><material name="orange"/></visual></link>
  <link name="imu_link"><visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.08 0.08 0.08"/></geometry><material name="white"/></visual></link>
  <joint name="base_to_turntable" type="fixed"><parent link="base_link"/><child link="turntable_base"/><origin xyz="0 0 0" rpy="0.0 -0.0 -1.5707963267948966"/></joint>
  <joint name="outer" type="revolute"><parent link="turntable_base"/><child link="outer_gimbal"/><origin xyz="0 0 0" rpy="0.0 -0.0 0.0"/><axis xyz="0 0 1"/><limit lower="-1e9" upper="1e9" effort="0" velocity="10"/></joint>
  <joint name="inner" type="revolute"><parent link="outer_gimbal"/><child link="inner_gimbal"/><origin xyz="0 0 0" rpy="0.0 -0.0 0.0"/><axis xyz="1 0 0"/><limit lower="-1e9" upper="1e9" effort="0" velocity="10"/></joint>
  <joint name="mounting" type="fixed"><parent link="inner_gimbal"/><child link="imu_link"/><origin xyz="0 0 0" rpy="0.0 -0.0 0.0"/></joint>
</robot>
