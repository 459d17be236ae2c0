<?xml version="1.0"?>
<!--
  A made-up chain that exercises what the Panda does not (teleop_common::robot tests and
  deploy/robots/check_pinocchio.py): base "base", tip "tool"; joints j1 (revolute),
  j2 (continuous, unaligned axis), j3 (prismatic), j4 (revolute); rotated inertial frames;
  a massive fixed link before the first joint (fixed to the base, ignored); a fixed joint
  between two moving ones; a side branch through a revolute joint (locked at 0); and a
  payload below the tip (merged into the last body).
-->
<robot name="mixed_chain">
  <link name="base"/>
  <link name="mount">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <joint name="mount_joint" type="fixed">
    <origin xyz="0.1 0 0.2" rpy="0.1 0.2 0.3"/>
    <parent link="base"/>
    <child link="mount"/>
  </joint>
  <link name="l1">
    <inertial>
      <origin xyz="0.02 -0.01 0.12" rpy="0.3 -0.2 0.7"/>
      <mass value="2.5"/>
      <inertia ixx="0.03" ixy="0.001" ixz="-0.002" iyy="0.025" iyz="0.0015" izz="0.012"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <origin xyz="0 0 0.3" rpy="0 0 0.5"/>
    <parent link="mount"/>
    <child link="l1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="50" velocity="2"/>
    <dynamics damping="0.2" friction="0.1"/>
  </joint>
  <link name="l2">
    <inertial>
      <origin xyz="0.15 0.01 -0.02" rpy="-0.4 0.9 0.1"/>
      <mass value="1.8"/>
      <inertia ixx="0.004" ixy="-0.0005" ixz="0.0003" iyy="0.02" iyz="0.0002" izz="0.021"/>
    </inertial>
  </link>
  <joint name="j2" type="continuous">
    <origin xyz="0.05 0.1 0.2" rpy="1.0 -0.4 0.2"/>
    <parent link="l1"/>
    <child link="l2"/>
    <axis xyz="0 0.6 0.8"/>
    <dynamics damping="0.15"/>
  </joint>
  <link name="l2_ext">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0.2 0.1 -0.3"/>
      <mass value="0.7"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0025"/>
    </inertial>
  </link>
  <joint name="l2_ext_joint" type="fixed">
    <origin xyz="0.3 0 0" rpy="0 0.5 0"/>
    <parent link="l2"/>
    <child link="l2_ext"/>
  </joint>
  <link name="sidearm">
    <inertial>
      <origin xyz="0 0.05 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="sidearm_joint" type="revolute">
    <origin xyz="0.1 0 0.05" rpy="0 0 0.3"/>
    <parent link="l2"/>
    <child link="sidearm"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="5" velocity="1"/>
  </joint>
  <link name="l3">
    <inertial>
      <origin xyz="0.0 0.02 0.05" rpy="0 0.3 0"/>
      <mass value="1.1"/>
      <inertia ixx="0.003" ixy="0.0002" ixz="0" iyy="0.003" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="j3" type="prismatic">
    <origin xyz="0.1 0.02 0" rpy="0.3 0 0"/>
    <parent link="l2_ext"/>
    <child link="l3"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.3" effort="100" velocity="0.5"/>
    <dynamics damping="3"/>
  </joint>
  <link name="l4">
    <inertial>
      <origin xyz="0.01 0 0.04" rpy="0.5 0.5 0.5"/>
      <mass value="0.6"/>
      <inertia ixx="0.0008" ixy="0" ixz="0.0001" iyy="0.0009" iyz="0" izz="0.0005"/>
    </inertial>
  </link>
  <joint name="j4" type="revolute">
    <origin xyz="0 0 0.15" rpy="-0.5 0 0.2"/>
    <parent link="l3"/>
    <child link="l4"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="3"/>
    <dynamics damping="0.05"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <origin xyz="0 0 0.1" rpy="0 0 1.2"/>
    <parent link="l4"/>
    <child link="tool"/>
  </joint>
  <link name="payload">
    <inertial>
      <origin xyz="0.01 0.02 0.03" rpy="0.1 0.2 0.3"/>
      <mass value="0.25"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.00015"/>
    </inertial>
  </link>
  <joint name="payload_joint" type="fixed">
    <origin xyz="0 0 0.05" rpy="0.4 0 0"/>
    <parent link="tool"/>
    <child link="payload"/>
  </joint>
</robot>
