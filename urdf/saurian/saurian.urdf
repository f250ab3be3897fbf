<?xml version="1.0"?>
<!-- Saurian: five-link planar biped on a boom (Table 1 of the paper; see
     shared/notes/conventions.md). Every joint axis is +y; a positive angle
     rotates +z toward +x. Zero configuration: torso upright, legs straight
     down. The boom is the chain hip_x (prismatic x), hip_z (prismatic z),
     torso_pitch (revolute y): a planar joint of the torso whose origin is the hip. -->
<robot name="saurian" xmlns:drake="http://drake.mit.edu">
  <material name="torso"><color rgba="0.2 0.4 0.8 1"/></material>
  <material name="left"><color rgba="0.85 0.35 0.2 1"/></material>
  <material name="right"><color rgba="0.3 0.7 0.3 1"/></material>
  <material name="foot"><color rgba="0.1 0.1 0.1 1"/></material>
  <material name="boom"><color rgba="0.6 0.6 0.6 1"/></material>

  <link name="boom_slider"/>
  <joint name="hip_x" type="prismatic">
    <parent link="world"/>
    <child link="boom_slider"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000" upper="1000" effort="0" velocity="100"/>
  </joint>
  <!-- The boom rod (visual only) rides with the hip. -->
  <link name="boom">
    <visual>
      <origin xyz="0 0.3 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.006" length="0.6"/></geometry>
      <material name="boom"/>
    </visual>
  </link>
  <joint name="hip_z" type="prismatic">
    <parent link="boom_slider"/>
    <child link="boom"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000" upper="1000" effort="0" velocity="100"/>
  </joint>

  <!-- Torso: its frame origin is the hip; it extends 0.291 m upward. -->
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.062"/>
      <mass value="2.5"/>
      <inertia ixx="0.014" ixy="0" ixz="0" iyy="0.014" iyz="0" izz="0.0014"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1455"/>
      <geometry><box size="0.05 0.06 0.291"/></geometry>
      <material name="torso"/>
    </visual>
    <collision name="torso_collision">
      <origin xyz="0 0 0.1455"/>
      <geometry><box size="0.05 0.06 0.291"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="0.6"/>
        <drake:mu_static value="0.6"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <joint name="torso_pitch" type="continuous">
    <parent link="boom"/>
    <child link="torso"/>
    <axis xyz="0 1 0"/>
  </joint>

  <!-- left leg: thigh from the hip down, shin from the knee down, point foot at the shin end. -->
  <link name="left_thigh">
    <inertial>
      <origin xyz="0 0 -0.086"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0925"/>
      <geometry><box size="0.03 0.02 0.185"/></geometry>
      <material name="left"/>
    </visual>
    <collision name="left_thigh_collision">
      <origin xyz="0 0 -0.0925"/>
      <geometry><capsule radius="0.012" length="0.155"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="0.6"/>
        <drake:mu_static value="0.6"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <joint name="left_hip" type="revolute">
    <parent link="torso"/>
    <child link="left_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="1.8" effort="5" velocity="25"/>
  </joint>
  <link name="left_shin">
    <inertial>
      <origin xyz="0 0 -0.055"/>
      <mass value="0.4"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0925"/>
      <geometry><box size="0.02 0.02 0.185"/></geometry>
      <material name="left"/>
    </visual>
    <collision name="left_shin_collision">
      <origin xyz="0 0 -0.0775"/>
      <geometry><capsule radius="0.008" length="0.135"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="0.6"/>
        <drake:mu_static value="0.6"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <joint name="left_knee" type="revolute">
    <parent link="left_thigh"/>
    <child link="left_shin"/>
    <origin xyz="0 0 -0.185"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="2.4" effort="5" velocity="25"/>
  </joint>
  <!-- The point foot: the frame of this massless link is the foot point; the
       collision sphere sits on top of it so that its lowest point is the foot. -->
  <link name="left_foot">
    <visual>
      <origin xyz="0 0 0.008"/>
      <geometry><sphere radius="0.008"/></geometry>
      <material name="foot"/>
    </visual>
    <collision name="left_foot_collision">
      <origin xyz="0 0 0.008"/>
      <geometry><sphere radius="0.008"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="0.6"/>
        <drake:mu_static value="0.6"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <joint name="left_ankle" type="fixed">
    <parent link="left_shin"/>
    <child link="left_foot"/>
    <origin xyz="0 0 -0.185"/>
  </joint>

  <!-- right leg: thigh from the hip down, shin from the knee down, point foot at the shin end. -->
  <link name="right_thigh">
    <inertial>
      <origin xyz="0 0 -0.086"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0925"/>
      <geometry><box size="0.03 0.02 0.185"/></geometry>
      <material name="right"/>
    </visual>
    <collision name="right_thigh_collision">
      <origin xyz="0 0 -0.0925"/>
      <geometry><capsule radius="0.012" length="0.155"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="0.6"/>
        <drake:mu_static value="0.6"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <joint name="right_hip" type="revolute">
    <parent link="torso"/>
    <child link="right_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="1.8" effort="5" velocity="25"/>
  </joint>
  <link name="right_shin">
    <inertial>
      <origin xyz="0 0 -0.055"/>
      <mass value="0.4"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0925"/>
      <geometry><box size="0.02 0.02 0.185"/></geometry>
      <material name="right"/>
    </visual>
    <collision name="right_shin_collision">
      <origin xyz="0 0 -0.0775"/>
      <geometry><capsule radius="0.008" length="0.135"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="0.6"/>
        <drake:mu_static value="0.6"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <joint name="right_knee" type="revolute">
    <parent link="right_thigh"/>
    <child link="right_shin"/>
    <origin xyz="0 0 -0.185"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="2.4" effort="5" velocity="25"/>
  </joint>
  <!-- The point foot: the frame of this massless link is the foot point; the
       collision sphere sits on top of it so that its lowest point is the foot. -->
  <link name="right_foot">
    <visual>
      <origin xyz="0 0 0.008"/>
      <geometry><sphere radius="0.008"/></geometry>
      <material name="foot"/>
    </visual>
    <collision name="right_foot_collision">
      <origin xyz="0 0 0.008"/>
      <geometry><sphere radius="0.008"/></geometry>
      <drake:proximity_properties>
        <drake:mu_dynamic value="0.6"/>
        <drake:mu_static value="0.6"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <joint name="right_ankle" type="fixed">
    <parent link="right_shin"/>
    <child link="right_foot"/>
    <origin xyz="0 0 -0.185"/>
  </joint>

  <transmission name="left_hip_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="left_hip"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="left_hip_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="right_hip_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="right_hip"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="right_hip_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="left_knee_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="left_knee"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="left_knee_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="right_knee_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="right_knee"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="right_knee_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>

  <!-- The robot's links never collide with each other, only with the terrain. -->
  <drake:collision_filter_group name="robot">
    <drake:member link="torso"/>
    <drake:member link="left_thigh"/>
    <drake:member link="left_shin"/>
    <drake:member link="left_foot"/>
    <drake:member link="right_thigh"/>
    <drake:member link="right_shin"/>
    <drake:member link="right_foot"/>
    <drake:ignored_collision_filter_group name="robot"/>
  </drake:collision_filter_group>
</robot>
