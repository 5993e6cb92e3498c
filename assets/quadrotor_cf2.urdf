<?xml version="1.0"?>
<!-- A Crazyflie 2.x quadrotor, X configuration.  Figures and their sources:
     sim/vehicles.py (RotorPy 3.0 crazyflie_params: 0.030 kg, Ixx = Iyy = 1.43e-5,
     Izz = 2.89e-5 kg m^2, arm 0.043 m); sim/quadrotor.py overrides mass and
     inertia from the preset.  The collision shape is a flat box spanning the
     rotor discs: half-extent arm / sqrt(2) + 23 mm prop radius = 0.0534 m,
     29 mm tall (Bitcraze), as QuadParams.collision_half_extent says.  A one-axis pitch gimbal carries the depth camera at
     the front of the body (camera link: x forward, y left, z up; the optical
     frame is derived in sim/quadrotor.py).  The gimbal link is nearly massless so the
     centre of mass stays at the body origin, where the rotor wrench is applied. -->
<robot name="leafnbv_quadrotor_cf2">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.030"/>
      <inertia ixx="1.43e-5" ixy="0" ixz="0" iyy="1.43e-5" iyz="0" izz="2.89e-5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.012"/></geometry>
      <material name="body"><color rgba="0.15 0.15 0.18 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0.7853981"/>
      <geometry><box size="0.086 0.006 0.004"/></geometry>
      <material name="arm"><color rgba="0.3 0.3 0.32 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 -0.7853981"/>
      <geometry><box size="0.086 0.006 0.004"/></geometry>
      <material name="arm"><color rgba="0.3 0.3 0.32 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1068 0.1068 0.029"/></geometry>
    </collision>
  </link>
  <link name="gimbal_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.00001"/>
      <inertia ixx="1e-10" ixy="0" ixz="0" iyy="1e-10" iyz="0" izz="1e-10"/>
    </inertial>
    <visual>
      <origin xyz="0.006 0 0" rpy="0 0 0"/>
      <geometry><box size="0.012 0.04 0.02"/></geometry>
      <material name="camera"><color rgba="0.7 0.7 0.75 1"/></material>
    </visual>
  </link>
  <joint name="gimbal_pitch" type="revolute">
    <parent link="base_link"/>
    <child link="gimbal_link"/>
    <origin xyz="0.03 0 -0.004" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="0.01" velocity="6.0"/>
  </joint>
</robot>
