<?xml version="1.0"?>
<!--
  A 3-dof arm in the spirit of the UNIPI SoftArm (Schiavi, Flacco, Bicchi):
  base yaw, shoulder pitch, elbow pitch, each joint driven by an antagonistic
  pair of McKibben muscles (see actuators.toml). Dimensions and masses are
  chosen, not measured: README.md in this folder gives the reasoning.

  Frames: z up. At q = 0 the upper arm and the forearm point along +x.
  A positive pitch rotation (about +y) lowers the distal link.
  Collision geometry: URDF has no capsule, so every link is a cylinder here and
  actuators.toml's [collision] table names the cylinders that load_arm turns
  into capsules of the same radius and length (the URDF link specification
  allows boxes, cylinders, spheres and meshes only; the docs' "Sources" page,
  "Tools and their quirks").
-->
<robot name="softarm">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.0251" ixy="0" ixz="0" iyy="0.0251" iyz="0" izz="0.0054"/>
    </inertial>
    <collision name="base_column">
      <origin xyz="0 0 0.14" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.28"/></geometry>
    </collision>
  </link>

  <joint name="base_yaw" type="revolute">
    <parent link="base_link"/>
    <child link="turret"/>
    <origin xyz="0 0 0.30" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="13.8" velocity="3.0"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>

  <link name="turret">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.00093" ixy="0" ixz="0" iyy="0.00093" iyz="0" izz="0.00100"/>
    </inertial>
    <collision name="turret_body">
      <origin xyz="0 0 0.04" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.12"/></geometry>
    </collision>
  </link>

  <joint name="shoulder_pitch" type="revolute">
    <parent link="turret"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.3" upper="1.0" effort="26.0" velocity="3.0"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>

  <link name="upper_arm">
    <!-- 1.2 kg: a 0.35 m aluminium tube with the elbow muscles' fittings. -->
    <inertial>
      <origin xyz="0.175 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00096" ixy="0" ixz="0" iyy="0.01273" iyz="0" izz="0.01273"/>
    </inertial>
    <collision name="upper_arm_capsule">
      <origin xyz="0.175 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.35"/></geometry>
    </collision>
  </link>

  <joint name="elbow_pitch" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.35 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="13.8" velocity="3.0"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>

  <link name="forearm">
    <!-- 0.6 kg tube of 0.30 m plus a 0.2 kg end piece at 0.28 m:
         mass 0.8 kg, centre of mass at x = (0.6*0.15 + 0.2*0.28)/0.8 = 0.1825 m;
         inertia about the COM: tube 0.6*0.3^2/12 + 0.6*(0.1825-0.15)^2
         plus end piece 0.2*(0.28-0.1825)^2 = 0.00450 + 0.00063 + 0.00190. -->
    <inertial>
      <origin xyz="0.1825 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.00060" ixy="0" ixz="0" iyy="0.00703" iyz="0" izz="0.00703"/>
    </inertial>
    <collision name="forearm_capsule">
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.30"/></geometry>
    </collision>
  </link>

  <link name="tool"/>
  <joint name="tool_fixed" type="fixed">
    <parent link="forearm"/>
    <child link="tool"/>
    <origin xyz="0.30 0 0" rpy="0 0 0"/>
  </joint>
</robot>
