<?xml version="1.0"?>
<!--
  A 4-DOF RRPR surgical manipulator like the slave of the paper's experiment
  (section 7, a tool for beating-heart surgery): base yaw (revolute about z),
  shoulder pitch (revolute about y), tool insertion (prismatic along the
  shaft) and tool roll (revolute about the shaft).

  Dimensions and masses are those of a bench-top surgical tool holder:
  shoulder 20 cm above the base, a 25 cm arm, a 20 cm shaft sliding 0-15 cm,
  a 3 cm tool head. The end effector `tool_tip` lies on the roll axis, so the
  roll joint does not move the tip position: for position tasks (xyz) the arm
  is redundant by one and the roll joint lives in the null space.

  The tool tip carries a massless box grasp pad for contact with the sponge.
-->
<robot name="rrpr">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="2.0"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.0067"/>
    </inertial>
    <visual><origin xyz="0 0 0.05"/><geometry><box size="0.12 0.12 0.1"/></geometry></visual>
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.12 0.12 0.1"/></geometry></collision>
  </link>

  <joint name="yaw" type="revolute">
    <parent link="base_link"/>
    <child link="turret"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="20" velocity="3"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <link name="turret">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="0.6"/>
      <inertia ixx="7.4e-4" ixy="0" ixz="0" iyy="7.4e-4" iyz="0" izz="4.8e-4"/>
    </inertial>
    <visual><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.04" length="0.1"/></geometry></visual>
    <collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.04" length="0.1"/></geometry></collision>
  </link>

  <joint name="pitch" type="revolute">
    <parent link="turret"/>
    <child link="arm"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.4" upper="1.4" effort="20" velocity="3"/>
  </joint>

  <link name="arm">
    <inertial>
      <origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/>
      <mass value="0.4"/>
      <!-- rod along the arm: inertia given in a frame whose z is the rod axis -->
      <inertia ixx="2.1e-3" ixy="0" ixz="0" iyy="2.1e-3" iyz="0" izz="1.8e-4"/>
    </inertial>
    <visual><origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.03" length="0.25"/></geometry></visual>
    <collision><origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.03" length="0.25"/></geometry></collision>
  </link>

  <joint name="insert" type="prismatic">
    <parent link="arm"/>
    <child link="shaft"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.0" upper="0.15" effort="60" velocity="0.5"/>
  </joint>

  <link name="shaft">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
      <mass value="0.15"/>
      <inertia ixx="5.0e-4" ixy="0" ixz="0" iyy="5.0e-4" iyz="0" izz="1.2e-5"/>
    </inertial>
    <visual><origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.008" length="0.2"/></geometry></visual>
    <collision><origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.008" length="0.2"/></geometry></collision>
  </link>

  <joint name="roll" type="revolute">
    <parent link="shaft"/>
    <child link="tool"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="2" velocity="6"/>
  </joint>

  <link name="tool">
    <inertial>
      <origin xyz="0.015 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="1.0e-5" ixy="0" ixz="0" iyy="1.4e-5" iyz="0" izz="1.4e-5"/>
    </inertial>
    <visual><origin xyz="0.015 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.012" length="0.03"/></geometry></visual>
  </link>

  <joint name="tool_tip_fixed" type="fixed">
    <parent link="tool"/>
    <child link="tool_tip"/>
    <origin xyz="0.03 0 0" rpy="0 0 0"/>
  </joint>

  <!-- End effector with the grasp pad: a 2 x 5 x 5 cm box, massless. -->
  <link name="tool_tip">
    <visual><geometry><box size="0.02 0.05 0.05"/></geometry></visual>
    <collision><geometry><box size="0.02 0.05 0.05"/></geometry></collision>
  </link>
</robot>
