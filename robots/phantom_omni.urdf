<?xml version="1.0"?>
<!--
  A 3-DOF haptic master like the Phantom Omni / Geomagic Touch: base yaw
  (waist), shoulder and elbow; the 3-DOF gimbal is fixed (its joints are not
  actuated on the real device either) and lumped into the stylus.

  Public figures: both arm segments 133.35 mm (5.25 in), device mass
  1.79 kg (almost all in the base), peak force 3.3 N at the stylus, i.e.
  about 0.44 N m at the motors through 133 mm: effort limits 0.45 N m.
  Segment masses are those of the light aluminium/plastic links.

  At q = 0 the upper arm points along +x and the forearm straight down (-z),
  the device's home pose, well away from the elbow singularity.
-->
<robot name="phantom_omni">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.04"/>
      <mass value="1.5"/>
      <inertia ixx="4.0e-3" ixy="0" ixz="0" iyy="4.0e-3" iyz="0" izz="6.0e-3"/>
    </inertial>
    <visual><origin xyz="0 0 0.04"/><geometry><box size="0.16 0.16 0.08"/></geometry></visual>
  </link>

  <joint name="waist" type="revolute">
    <parent link="base"/>
    <child link="turret"/>
    <origin xyz="0 0 0.09"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="0.45" velocity="10"/>
  </joint>

  <link name="turret">
    <inertial>
      <origin xyz="0 0 0.01"/>
      <mass value="0.08"/>
      <inertia ixx="3.0e-5" ixy="0" ixz="0" iyy="3.0e-5" iyz="0" izz="4.0e-5"/>
    </inertial>
    <visual><origin xyz="0 0 0.01"/><geometry><cylinder radius="0.03" length="0.04"/></geometry></visual>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="turret"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.02"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6" upper="1.4" effort="0.45" velocity="10"/>
  </joint>

  <link name="upper_arm">
    <inertial>
      <origin xyz="0.066675 0 0"/>
      <mass value="0.035"/>
      <inertia ixx="2.0e-6" ixy="0" ixz="0" iyy="5.2e-5" iyz="0" izz="5.2e-5"/>
    </inertial>
    <visual><origin xyz="0.066675 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.006" length="0.13335"/></geometry></visual>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.13335 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0" upper="1.2" effort="0.45" velocity="10"/>
  </joint>

  <link name="forearm">
    <inertial>
      <origin xyz="0 0 -0.07"/>
      <mass value="0.045"/>
      <inertia ixx="7.5e-5" ixy="0" ixz="0" iyy="7.5e-5" iyz="0" izz="3.0e-6"/>
    </inertial>
    <visual><origin xyz="0 0 -0.066675"/><geometry><cylinder radius="0.006" length="0.13335"/></geometry></visual>
  </link>

  <joint name="gimbal_fixed" type="fixed">
    <parent link="forearm"/>
    <child link="stylus"/>
    <origin xyz="0 0 -0.13335"/>
  </joint>

  <!-- End effector: the gimbal centre, where the operator's force acts. -->
  <link name="stylus">
    <inertial>
      <origin xyz="0 0 -0.01"/>
      <mass value="0.02"/>
      <inertia ixx="2.0e-6" ixy="0" ixz="0" iyy="2.0e-6" iyz="0" izz="1.0e-6"/>
    </inertial>
    <visual><geometry><sphere radius="0.01"/></geometry></visual>
    <collision><geometry><sphere radius="0.01"/></geometry></collision>
  </link>
</robot>
