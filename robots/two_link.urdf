<?xml version="1.0"?>
<!--
  The planar two-link arm of the paper's simulation (section 6):
  m1 = m2 = 0.5 kg, l1 = l2 = 0.75 m, revolute joints about z, moving in the
  x-y plane of the base frame.

  Mass distribution: each link is a uniform slender rod (centre of mass at
  l/2, izz = iyy = m l^2 / 12 = 0.0234375 kg m^2, ixx = 1e-4 for a 2 cm
  radius). The paper gives only m and l, which fit either a rod or a point
  mass at the link tip; a rod is a real rigid body with a positive-definite
  inertia, which the physics engine needs, and is what a physical link of
  that length and mass is.

  The end effector `tip` sits at the end of link 2 and carries a massless
  box grasp pad (collision only) for contact with the sponge.
-->
<robot name="two_link">
  <link name="base_link">
    <visual>
      <geometry><cylinder radius="0.05" length="0.04"/></geometry>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="200" velocity="10"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.375 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.0234375" iyz="0" izz="0.0234375"/>
    </inertial>
    <visual>
      <origin xyz="0.375 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.75"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.375 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.75"/></geometry>
    </collision>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.75 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="200" velocity="10"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.375 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.0234375" iyz="0" izz="0.0234375"/>
    </inertial>
    <visual>
      <origin xyz="0.375 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.75"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.375 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.75"/></geometry>
    </collision>
  </link>

  <joint name="tip_fixed" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.75 0 0" rpy="0 0 0"/>
  </joint>

  <!-- End effector with the grasp pad: a 4 x 5 x 8 cm box, massless (taller
       than the 4 cm link so objects rest on the pad, not on the link). -->
  <link name="tip">
    <visual>
      <geometry><box size="0.04 0.05 0.08"/></geometry>
    </visual>
    <collision>
      <geometry><box size="0.04 0.05 0.08"/></geometry>
    </collision>
  </link>
</robot>
