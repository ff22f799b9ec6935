<?xml version="1.0"?>
<!--
  The paper's two-link SCARA arm (after Spong) as a URDF: two uniform rods of mass m = 1 kg and
  length l = 1 m turning about parallel vertical z axes. Each rod's centre of mass is at
  (l/2, 0, 0) of its own frame and its inertia about the centre is Izz = m l²/12 = 1/12 kg·m²
  (Iyy = Izz as for any thin rod along x; Ixx is the small spin inertia of the rod about its own
  axis; neither enters planar motion about z). Joint 2 is at (l, 0, 0) of link 1's frame.
  Effort limit 15 N·m per joint, position limits ±π.

  `base_link` is the root (its inertial is ignored: it does not move); `tool0` is a massless
  frame at the tip of link 2 on a fixed joint, folded into link 2 by the loader.

  Loaded by `plant_sim::chain::chain_from_urdf`; with gravity (0, 0, 0) it is exactly
  `plant_sim::Scara2` with m = l = 1, and with gravity (0, −g, 0) it is `Scara2` with that g.
-->
<robot name="two_link_scara">
  <link name="base_link">
    <inertial>
      <mass value="0.1"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="15" velocity="10"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.08333333333333333" iyz="0" izz="0.08333333333333333"/>
    </inertial>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="15" velocity="10"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.08333333333333333" iyz="0" izz="0.08333333333333333"/>
    </inertial>
  </link>

  <joint name="tool0_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool0"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tool0"/>
</robot>
