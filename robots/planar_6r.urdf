<?xml version="1.0"?>
<!-- The 6R planar arm of Kazemipour et al.: six revolute joints about z,
     links of 0.5 m along x. Pinocchio gives a frame at each joint (joint1..joint6)
     and the fixed joint tip_joint gives the end-effector frame "tip". -->
<robot name="planar_6r">
  <material name="blue"><color rgba="0.20 0.35 0.75 1"/></material>
  <material name="orange"><color rgba="0.90 0.50 0.10 1"/></material>
  <material name="grey"><color rgba="0.30 0.30 0.30 1"/></material>
  <link name="base">
    <visual><origin xyz="0 0 -0.03"/><geometry><cylinder radius="0.08" length="0.04"/></geometry><material name="grey"/></visual>
  </link>
  <link name="link1">
    <visual><origin xyz="0.25 0 0"/><geometry><box size="0.5 0.05 0.03"/></geometry><material name="blue"/></visual>
    <visual><geometry><cylinder radius="0.04" length="0.05"/></geometry><material name="orange"/></visual>
    <inertial><origin xyz="0.25 0 0"/><mass value="1.0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.021" iyz="0" izz="0.021"/></inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0.0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="100" velocity="1.0"/>
  </joint>
  <link name="link2">
    <visual><origin xyz="0.25 0 0"/><geometry><box size="0.5 0.05 0.03"/></geometry><material name="blue"/></visual>
    <visual><geometry><cylinder radius="0.04" length="0.05"/></geometry><material name="orange"/></visual>
    <inertial><origin xyz="0.25 0 0"/><mass value="1.0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.021" iyz="0" izz="0.021"/></inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="100" velocity="1.0"/>
  </joint>
  <link name="link3">
    <visual><origin xyz="0.25 0 0"/><geometry><box size="0.5 0.05 0.03"/></geometry><material name="blue"/></visual>
    <visual><geometry><cylinder radius="0.04" length="0.05"/></geometry><material name="orange"/></visual>
    <inertial><origin xyz="0.25 0 0"/><mass value="1.0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.021" iyz="0" izz="0.021"/></inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="100" velocity="1.0"/>
  </joint>
  <link name="link4">
    <visual><origin xyz="0.25 0 0"/><geometry><box size="0.5 0.05 0.03"/></geometry><material name="blue"/></visual>
    <visual><geometry><cylinder radius="0.04" length="0.05"/></geometry><material name="orange"/></visual>
    <inertial><origin xyz="0.25 0 0"/><mass value="1.0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.021" iyz="0" izz="0.021"/></inertial>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="100" velocity="1.0"/>
  </joint>
  <link name="link5">
    <visual><origin xyz="0.25 0 0"/><geometry><box size="0.5 0.05 0.03"/></geometry><material name="blue"/></visual>
    <visual><geometry><cylinder radius="0.04" length="0.05"/></geometry><material name="orange"/></visual>
    <inertial><origin xyz="0.25 0 0"/><mass value="1.0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.021" iyz="0" izz="0.021"/></inertial>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="100" velocity="1.0"/>
  </joint>
  <link name="link6">
    <visual><origin xyz="0.25 0 0"/><geometry><box size="0.5 0.05 0.03"/></geometry><material name="blue"/></visual>
    <visual><geometry><cylinder radius="0.04" length="0.05"/></geometry><material name="orange"/></visual>
    <inertial><origin xyz="0.25 0 0"/><mass value="1.0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.021" iyz="0" izz="0.021"/></inertial>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="100" velocity="1.0"/>
  </joint>
  <link name="tip">
    <visual><geometry><sphere radius="0.03"/></geometry><material name="orange"/></visual>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link6"/><child link="tip"/><origin xyz="0.5 0 0"/>
  </joint>
</robot>
