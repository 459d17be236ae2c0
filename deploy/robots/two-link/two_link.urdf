<?xml version="1.0"?>
<!--
  The paper's planar two-link arm (teleop_common::model::TwoLinkParams::default(), Table I),
  as URDF for teleop_common::robot::Chain: base "base", tip "ee", joints "joint1", "joint2".

  Both joints turn about z and the arm moves in the base's x-y plane, so gravity along the
  base's z ([0, 0, -9.81], the chain's default) does no work: the arm is horizontal, g(q) = 0.
  l1 = 1 m, le = 2 m (the end effector "ee"), m1 = 1 kg, me = 3 kg, lc1 = 0.5 m, lce = 1 m,
  I1 = 1/12 kg m², Ie = 2/5 kg m² (about each centre of mass, about z), friction 0.
  The in-plane dynamics depend only on izz, the masses and the centres of mass; ixx and iyy
  are there only to make each link a physical, positive-definite body (a thin bar along x).
-->
<robot name="two_link">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.08333333333333333" iyz="0" izz="0.08333333333333333"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.4" iyz="0" izz="0.4"/>
    </inertial>
  </link>
  <link name="ee"/>
  <joint name="joint1" type="continuous">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0"/>
  </joint>
  <joint name="joint2" type="continuous">
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0"/>
  </joint>
  <joint name="ee_joint" type="fixed">
    <origin xyz="2 0 0" rpy="0 0 0"/>
    <parent link="link2"/>
    <child link="ee"/>
  </joint>
</robot>
