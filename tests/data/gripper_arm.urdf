<?xml version="1.0"?>
<!-- Test robot: a continuous base joint, a revolute joint, and a two-finger
     gripper whose second finger mimics the first (q_b = 2 q_a - 0.01). -->
<robot name="gripper_arm">
  <link name="base"/>
  <link name="turntable"/>
  <link name="arm"/>
  <link name="finger_a"/>
  <link name="finger_b"/>
  <joint name="spin" type="continuous">
    <parent link="base"/><child link="turntable"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit effort="10" velocity="2.0"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="turntable"/><child link="arm"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
    <limit lower="-1.0" upper="1.0" effort="10" velocity="1.5"/>
  </joint>
  <joint name="finger_a_joint" type="prismatic">
    <parent link="arm"/><child link="finger_a"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.04" effort="10" velocity="0.1"/>
  </joint>
  <joint name="finger_b_joint" type="prismatic">
    <parent link="arm"/><child link="finger_b"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.04" effort="10" velocity="0.1"/>
    <mimic joint="finger_a_joint" multiplier="2.0" offset="-0.01"/>
  </joint>
</robot>
