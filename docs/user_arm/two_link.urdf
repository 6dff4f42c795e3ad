<?xml version="1.0"?>
<!--
  A user's own arm for the "Your own robot" page: two pitch joints in a
  vertical plane on a fixed column. Inertials are required (the dynamics
  use them); collision shapes may be boxes, spheres, cylinders or meshes.
-->
<robot name="two_link">
  <link name="column">
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.056" ixy="0" ixz="0" iyy="0.056" iyz="0" izz="0.008"/>
    </inertial>
    <collision name="column_box">
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 0.4"/></geometry>
    </collision>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="column"/>
    <child link="upper_link"/>
    <origin xyz="0 0 0.45" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.2" effort="20.0" velocity="3.0"/>
  </joint>

  <link name="upper_link">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.0079" iyz="0" izz="0.0079"/>
    </inertial>
    <collision name="upper_tube">
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.30"/></geometry>
    </collision>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="upper_link"/>
    <child link="fore_link"/>
    <origin xyz="0.30 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="10.0" velocity="3.0"/>
  </joint>

  <link name="fore_link">
    <inertial>
      <origin xyz="0.125 0 0" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0033" iyz="0" izz="0.0033"/>
    </inertial>
    <collision name="fore_tube">
      <origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.035" length="0.25"/></geometry>
    </collision>
  </link>
</robot>
