<?xml version="1.0"?>
<!-- hc-model test fixture: a ball joint (three revolute joints merged by
     <hc_spherical>) 0.2 m above the base, an arm, a prismatic slide along the arm
     and a fixed end frame "tip". Load it with and without free_floating_root. -->
<robot name="ball_arm">
  <link name="base">
    <inertial>
      <mass value="3.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>
    </inertial>
  </link>
  <link name="ball_a"/>
  <link name="ball_b"/>
  <link name="arm">
    <inertial>
      <origin xyz="0.2 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <collision>
      <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.4"/></geometry>
    </collision>
  </link>
  <link name="slider">
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
  </link>
  <link name="tip"/>

  <joint name="ball_x" type="revolute">
    <parent link="base"/>
    <child link="ball_a"/>
    <origin xyz="0 0 0.2"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" velocity="2" effort="30"/>
  </joint>
  <joint name="ball_y" type="revolute">
    <parent link="ball_a"/>
    <child link="ball_b"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" velocity="2" effort="30"/>
  </joint>
  <joint name="ball_z" type="revolute">
    <parent link="ball_b"/>
    <child link="arm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" velocity="2" effort="30"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="arm"/>
    <child link="slider"/>
    <origin xyz="0.4 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.1" velocity="0.5" effort="100"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="slider"/>
    <child link="tip"/>
    <origin xyz="0.05 0 0"/>
  </joint>

  <hc_spherical name="ball" joints="ball_x ball_y ball_z" max_angle="1.2"/>
</robot>
