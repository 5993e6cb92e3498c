<?xml version="1.0"?>
<!-- An AscTec Hummingbird-class quadrotor carrying a RealSense D405 on a one-axis pitch gimbal,
     X configuration.  Figures and their sources: sim/vehicles.py (RotorPy 3.0 hummingbird_params:
     0.500 kg, arm 0.17 m, rotor radius 0.10 m; D405 60 g, 42 x 42 x 23 mm, Intel).  sim/quadrotor.py
     sets the base's mass (vehicle + D405) and inertia from the preset.  The collision shape is a
     box spanning the rotor discs: half-extent arm / sqrt(2) + rotor radius = 0.2202 m, 0.08 m tall
     (height an estimate), as QuadParams.collision_half_extent says.  The D405 sits just ahead of
     the front rotor discs (gimbal axis 0.2367 m forward, 0.02 m below the rotor plane); its mass is
     carried by the base (the battery balances it), so the gimbal link is nearly massless and the
     centre of mass stays at the body origin, where the rotor wrench is applied. -->
<robot name="leafnbv_quadrotor_hummingbird">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.56"/>
      <inertia ixx="3.674e-3" ixy="0" ixz="0" iyy="7.066e-3" iyz="0" izz="1.039e-2"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.09 0.09 0.04"/></geometry>
      <material name="body"><color rgba="0.15 0.15 0.18 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0.7853981"/>
      <geometry><box size="0.34 0.012 0.01"/></geometry>
      <material name="arm"><color rgba="0.3 0.3 0.32 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 -0.7853981"/>
      <geometry><box size="0.34 0.012 0.01"/></geometry>
      <material name="arm"><color rgba="0.3 0.3 0.32 1"/></material>
    </visual>
    <visual>
      <origin xyz="0.1202 0.1202 0.012" rpy="0 0 0"/>
      <geometry><cylinder radius="0.10" length="0.002"/></geometry>
      <material name="rotor"><color rgba="0.6 0.6 0.65 0.4"/></material>
    </visual>
    <visual>
      <origin xyz="-0.1202 0.1202 0.012" rpy="0 0 0"/>
      <geometry><cylinder radius="0.10" length="0.002"/></geometry>
      <material name="rotor"><color rgba="0.6 0.6 0.65 0.4"/></material>
    </visual>
    <visual>
      <origin xyz="-0.1202 -0.1202 0.012" rpy="0 0 0"/>
      <geometry><cylinder radius="0.10" length="0.002"/></geometry>
      <material name="rotor"><color rgba="0.6 0.6 0.65 0.4"/></material>
    </visual>
    <visual>
      <origin xyz="0.1202 -0.1202 0.012" rpy="0 0 0"/>
      <geometry><cylinder radius="0.10" length="0.002"/></geometry>
      <material name="rotor"><color rgba="0.6 0.6 0.65 0.4"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.4404 0.4404 0.08"/></geometry>
    </collision>
  </link>
  <link name="gimbal_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.00001"/>
      <inertia ixx="1e-10" ixy="0" ixz="0" iyy="1e-10" iyz="0" izz="1e-10"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.023 0.042 0.042"/></geometry>
      <material name="camera"><color rgba="0.7 0.7 0.75 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.023 0.042 0.042"/></geometry>
    </collision>
  </link>
  <joint name="gimbal_pitch" type="revolute">
    <parent link="base_link"/>
    <child link="gimbal_link"/>
    <origin xyz="0.2367 0 -0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="0.2" velocity="6.0"/>
  </joint>
</robot>
