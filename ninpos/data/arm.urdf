<?xml version="1.0"?>
<!-- A small arm for the ninpos demo and tests: a turntable, shoulder and
     elbow (revolute), a wrist (continuous), a two-finger gripper (prismatic,
     the second finger mimics the first), a fixed tool frame, and a marker
     on a fixed joint (moved by hand: set_q never writes it). -->
<robot name="arm">
  <link name="base"/>
  <link name="turntable"/>
  <link name="upper_arm"/>
  <link name="forearm"/>
  <link name="wrist"/>
  <link name="finger_left"/>
  <link name="finger_right"/>
  <link name="tool"/>
  <link name="marker"/>

  <joint name="pan" type="revolute">
    <parent link="base"/>
    <child link="turntable"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" effort="10" velocity="1"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="turntable"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.2" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.57" upper="1.57" effort="10" velocity="1"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="1"/>
  </joint>
  <joint name="wrist_roll" type="continuous">
    <parent link="forearm"/>
    <child link="wrist"/>
    <origin xyz="0.4 0 0" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <joint name="grip" type="prismatic">
    <parent link="wrist"/>
    <child link="finger_left"/>
    <origin xyz="0 0.01 0.05" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="5" velocity="0.1"/>
  </joint>
  <joint name="grip_mirror" type="prismatic">
    <parent link="wrist"/>
    <child link="finger_right"/>
    <origin xyz="0 -0.01 0.05" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.04" upper="0" effort="5" velocity="0.1"/>
    <mimic joint="grip" multiplier="-1" offset="0"/>
  </joint>
  <joint name="tool_mount" type="fixed">
    <parent link="wrist"/>
    <child link="tool"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>
  <joint name="marker_joint" type="fixed">
    <parent link="base"/>
    <child link="marker"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
