<?xml version="1.0"?>
<!-- RABBIT: the five-link planar biped of Chevallereau et al. (2003), with the
     parameters of Westervelt, Grizzle et al. (2007), "Feedback Control of
     Dynamic Bipedal Robot Locomotion", as in FROST's
     example/rabbit/urdf/five_link_walker.urdf (github.com/ayonga/frost-dev).

     Written in this project's conventions (docs/conventions.md), not FROST's:
     every joint axis is +y and a positive angle rotates +z toward +x; the zero
     configuration is the torso upright and both legs hanging straight down, so
     the leg frames point DOWN the links (FROST's point up: its hip angle is pi
     with the leg hanging). Our h = q1_frost - pi, k = q2_frost, q_T = pitch.

     The boom is the chain base_x (prismatic x), base_z (prismatic z),
     base_pitch (continuous y) from the world through the massless links
     base_slider and boom: a planar joint of the torso whose origin is the hip.

     Inertias: the published model is planar and gives only i_yy about each
     link's centre of mass (FROST writes i_xx = i_zz = 0, which is not a
     physical inertia: Drake rejects or replaces it). Here i_yy is the
     published value, i_xx = i_yy and i_zz = i_yy / 10, which satisfies the
     triangle inequalities; i_xx and i_zz do not enter the sagittal-plane
     dynamics.

     Drives: the transmissions have mechanicalReduction 1, so that a joint's
     torque is the actuator's and this file's mass matrix is the links' alone.
     RABBIT's gear ratio (50) and rotor inertia (3.32e-4 kg m^2) belong to the
     robot file, not to this URDF. Effort limits: RABBIT's joint torque bound
     of 100 N m (FROST's example/rabbit/utils/setBounds.m bounds u to +-100).
     Velocity limits 20 rad/s (the same file's bound on the joint rates).
     Position limits: hips +-2.5 rad, knees [-0.1, 2.6] rad (a positive knee
     angle flexes the knee); they contain the same file's bounds on the
     joints, q1 in [2, 5] (h in [-1.14, 1.86]) and q2 in [0.5, 2]. -->
<robot name="rabbit" xmlns:drake="http://drake.mit.edu">
  <material name="torso"><color rgba="0.2 0.4 0.8 1"/></material>
  <material name="left"><color rgba="0.85 0.35 0.2 1"/></material>
  <material name="right"><color rgba="0.3 0.7 0.3 1"/></material>
  <material name="foot"><color rgba="0.1 0.1 0.1 1"/></material>
  <material name="boom"><color rgba="0.6 0.6 0.6 1"/></material>

  <link name="base_slider"/>
  <joint name="base_x" type="prismatic">
    <parent link="world"/>
    <child link="base_slider"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000" upper="1000" effort="0" velocity="100"/>
  </joint>
  <!-- The boom rod (visual only) rides with the hip. -->
  <link name="boom">
    <visual>
      <origin xyz="0 0.5 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.015" length="1.0"/></geometry>
      <material name="boom"/>
    </visual>
  </link>
  <joint name="base_z" type="prismatic">
    <parent link="base_slider"/>
    <child link="boom"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000" upper="1000" effort="0" velocity="100"/>
  </joint>

  <!-- Torso: its frame origin is the hip; it extends 0.625 m upward. -->
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.24"/>
      <mass value="12"/>
      <inertia ixx="1.33" ixy="0" ixz="0" iyy="1.33" iyz="0" izz="0.133"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.3125"/>
      <geometry><cylinder radius="0.03" length="0.625"/></geometry>
      <material name="torso"/>
    </visual>
    <collision name="torso_collision">
      <origin xyz="0 0 0.3125"/>
      <geometry><capsule radius="0.03" length="0.565"/></geometry>
        <drake:proximity_properties>
          <drake:mu_dynamic value="0.6"/>
          <drake:mu_static value="0.6"/>
        </drake:proximity_properties>
    </collision>
  </link>
  <joint name="base_pitch" type="continuous">
    <parent link="boom"/>
    <child link="torso"/>
    <axis xyz="0 1 0"/>
  </joint>

  <!-- left leg: femur from the hip down, tibia from the knee down, point foot (toe) at the tibia end. -->
  <link name="left_femur">
    <inertial>
      <origin xyz="0 0 -0.11"/>
      <mass value="6.8"/>
      <inertia ixx="0.47" ixy="0" ixz="0" iyy="0.47" iyz="0" izz="0.047"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2"/>
      <geometry><cylinder radius="0.025" length="0.4"/></geometry>
      <material name="left"/>
    </visual>
    <collision name="left_femur_collision">
      <origin xyz="0 0 -0.2"/>
      <geometry><capsule radius="0.025" length="0.34"/></geometry>
        <drake:proximity_properties>
          <drake:mu_dynamic value="0.6"/>
          <drake:mu_static value="0.6"/>
        </drake:proximity_properties>
    </collision>
  </link>
  <joint name="q1_left" type="revolute">
    <parent link="torso"/>
    <child link="left_femur"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="100" velocity="20"/>
  </joint>
  <link name="left_tibia">
    <inertial>
      <origin xyz="0 0 -0.24"/>
      <mass value="3.2"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.02"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2"/>
      <geometry><cylinder radius="0.02" length="0.4"/></geometry>
      <material name="left"/>
    </visual>
    <collision name="left_tibia_collision">
      <origin xyz="0 0 -0.1675"/>
      <geometry><capsule radius="0.02" length="0.285"/></geometry>
        <drake:proximity_properties>
          <drake:mu_dynamic value="0.6"/>
          <drake:mu_static value="0.6"/>
        </drake:proximity_properties>
    </collision>
  </link>
  <joint name="q2_left" type="revolute">
    <parent link="left_femur"/>
    <child link="left_tibia"/>
    <origin xyz="0 0 -0.4"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="2.6" effort="100" velocity="20"/>
  </joint>
  <!-- The point foot: the frame of this massless link is the foot point; the
       collision sphere sits on top of it so that its lowest point is the foot. -->
  <link name="left_toe">
    <visual>
      <origin xyz="0 0 0.02"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="foot"/>
    </visual>
    <collision name="left_toe_collision">
      <origin xyz="0 0 0.02"/>
      <geometry><sphere radius="0.02"/></geometry>
        <drake:proximity_properties>
          <drake:mu_dynamic value="0.6"/>
          <drake:mu_static value="0.6"/>
        </drake:proximity_properties>
    </collision>
  </link>
  <joint name="left_ankle" type="fixed">
    <parent link="left_tibia"/>
    <child link="left_toe"/>
    <origin xyz="0 0 -0.4"/>
  </joint>

  <!-- right leg: femur from the hip down, tibia from the knee down, point foot (toe) at the tibia end. -->
  <link name="right_femur">
    <inertial>
      <origin xyz="0 0 -0.11"/>
      <mass value="6.8"/>
      <inertia ixx="0.47" ixy="0" ixz="0" iyy="0.47" iyz="0" izz="0.047"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2"/>
      <geometry><cylinder radius="0.025" length="0.4"/></geometry>
      <material name="right"/>
    </visual>
    <collision name="right_femur_collision">
      <origin xyz="0 0 -0.2"/>
      <geometry><capsule radius="0.025" length="0.34"/></geometry>
        <drake:proximity_properties>
          <drake:mu_dynamic value="0.6"/>
          <drake:mu_static value="0.6"/>
        </drake:proximity_properties>
    </collision>
  </link>
  <joint name="q1_right" type="revolute">
    <parent link="torso"/>
    <child link="right_femur"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="100" velocity="20"/>
  </joint>
  <link name="right_tibia">
    <inertial>
      <origin xyz="0 0 -0.24"/>
      <mass value="3.2"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.02"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2"/>
      <geometry><cylinder radius="0.02" length="0.4"/></geometry>
      <material name="right"/>
    </visual>
    <collision name="right_tibia_collision">
      <origin xyz="0 0 -0.1675"/>
      <geometry><capsule radius="0.02" length="0.285"/></geometry>
        <drake:proximity_properties>
          <drake:mu_dynamic value="0.6"/>
          <drake:mu_static value="0.6"/>
        </drake:proximity_properties>
    </collision>
  </link>
  <joint name="q2_right" type="revolute">
    <parent link="right_femur"/>
    <child link="right_tibia"/>
    <origin xyz="0 0 -0.4"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="2.6" effort="100" velocity="20"/>
  </joint>
  <!-- The point foot: the frame of this massless link is the foot point; the
       collision sphere sits on top of it so that its lowest point is the foot. -->
  <link name="right_toe">
    <visual>
      <origin xyz="0 0 0.02"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="foot"/>
    </visual>
    <collision name="right_toe_collision">
      <origin xyz="0 0 0.02"/>
      <geometry><sphere radius="0.02"/></geometry>
        <drake:proximity_properties>
          <drake:mu_dynamic value="0.6"/>
          <drake:mu_static value="0.6"/>
        </drake:proximity_properties>
    </collision>
  </link>
  <joint name="right_ankle" type="fixed">
    <parent link="right_tibia"/>
    <child link="right_toe"/>
    <origin xyz="0 0 -0.4"/>
  </joint>

  <transmission name="q1_left_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="q1_left"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="q1_left_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="q1_right_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="q1_right"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="q1_right_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="q2_left_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="q2_left"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="q2_left_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="q2_right_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="q2_right"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="q2_right_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>

  <!-- The robot's links never collide with each other, only with the terrain. -->
  <drake:collision_filter_group name="robot">
    <drake:member link="torso"/>
    <drake:member link="left_femur"/>
    <drake:member link="left_tibia"/>
    <drake:member link="left_toe"/>
    <drake:member link="right_femur"/>
    <drake:member link="right_tibia"/>
    <drake:member link="right_toe"/>
    <drake:ignored_collision_filter_group name="robot"/>
  </drake:collision_filter_group>
</robot>
