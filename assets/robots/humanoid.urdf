<?xml version="1.0"?>
<!-- dynaplan humanoid: wheeled base, liftable torso, head camera, two 3-link arms with hands.
     Frames: x forward, y left, z up. Units: metres. Authored for dynaplan (MIT). -->
<robot name="dynaplan_humanoid">
  <link name="base_link">
    <collision><geometry><cylinder radius="0.28" length="0.30"/></geometry></collision>
    <visual><origin xyz="0 0 0.15" rpy="0 0 0"/><geometry><box size="0.50 0.50 0.30"/></geometry></visual>
  </link>
  <link name="torso">
    <visual><origin xyz="0 0 0.45" rpy="0 0 0"/><geometry><box size="0.30 0.40 0.90"/></geometry></visual>
  </link>
  <link name="head">
    <visual><origin xyz="0 0 0.12" rpy="0 0 0"/><geometry><box size="0.22 0.20 0.24"/></geometry></visual>
  </link>
  <link name="head_camera"/>
  <link name="right_upper_arm">
    <visual><origin xyz="0.15 0 0" rpy="0 0 0"/><geometry><box size="0.30 0.08 0.08"/></geometry></visual>
  </link>
  <link name="right_forearm">
    <visual><origin xyz="0.14 0 0" rpy="0 0 0"/><geometry><box size="0.28 0.07 0.07"/></geometry></visual>
  </link>
  <link name="right_hand">
    <visual><origin xyz="0.06 0 0" rpy="0 0 0"/><geometry><box size="0.12 0.08 0.04"/></geometry></visual>
  </link>
  <link name="right_palm"/>
  <link name="left_upper_arm">
    <visual><origin xyz="0.15 0 0" rpy="0 0 0"/><geometry><box size="0.30 0.08 0.08"/></geometry></visual>
  </link>
  <link name="left_forearm">
    <visual><origin xyz="0.14 0 0" rpy="0 0 0"/><geometry><box size="0.28 0.07 0.07"/></geometry></visual>
  </link>
  <link name="left_hand">
    <visual><origin xyz="0.06 0 0" rpy="0 0 0"/><geometry><box size="0.12 0.08 0.04"/></geometry></visual>
  </link>
  <link name="left_palm"/>

  <joint name="torso_lift" type="prismatic">
    <parent link="base_link"/><child link="torso"/>
    <origin xyz="0 0 0.30" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.75" upper="0.10" effort="500" velocity="0.2"/>
  </joint>
  <joint name="neck" type="revolute">
    <parent link="torso"/><child link="head"/>
    <origin xyz="0 0 0.95" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="20" velocity="1.0"/>
  </joint>
  <joint name="head_camera_mount" type="fixed">
    <parent link="head"/><child link="head_camera"/>
    <origin xyz="0.10 0 0.12" rpy="0 0 0"/>
  </joint>
  <joint name="right_shoulder" type="revolute">
    <parent link="torso"/><child link="right_upper_arm"/>
    <origin xyz="0.05 -0.24 0.80" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="3.0" effort="80" velocity="1.5"/>
  </joint>
  <joint name="right_elbow" type="revolute">
    <parent link="right_upper_arm"/><child link="right_forearm"/>
    <origin xyz="0.30 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="0.0" effort="60" velocity="1.5"/>
  </joint>
  <joint name="right_wrist" type="revolute">
    <parent link="right_forearm"/><child link="right_hand"/>
    <origin xyz="0.28 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1.6" upper="1.6" effort="20" velocity="2.0"/>
  </joint>
  <joint name="right_palm_tip" type="fixed">
    <parent link="right_hand"/><child link="right_palm"/>
    <origin xyz="0.12 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="left_shoulder" type="revolute">
    <parent link="torso"/><child link="left_upper_arm"/>
    <origin xyz="0.05 0.24 0.80" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="3.0" effort="80" velocity="1.5"/>
  </joint>
  <joint name="left_elbow" type="revolute">
    <parent link="left_upper_arm"/><child link="left_forearm"/>
    <origin xyz="0.30 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="0.0" effort="60" velocity="1.5"/>
  </joint>
  <joint name="left_wrist" type="revolute">
    <parent link="left_forearm"/><child link="left_hand"/>
    <origin xyz="0.28 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1.6" upper="1.6" effort="20" velocity="2.0"/>
  </joint>
  <joint name="left_palm_tip" type="fixed">
    <parent link="left_hand"/><child link="left_palm"/>
    <origin xyz="0.12 0 0" rpy="0 0 0"/>
  </joint>
</robot>
