# RABBIT: the five-link planar biped of Chevallereau et al. (2003), "RABBIT:
# a testbed for advanced control theory", IEEE Control Systems Magazine
# 23(5); its model as in Westervelt, Grizzle et al. (2007), "Feedback Control
# of Dynamic Bipedal Robot Locomotion", and FROST's
# example/rabbit/urdf/five_link_walker.urdf (github.com/ayonga/frost-dev).
# The URDF beside this file is in the project's conventions (its header says
# how it maps to FROST's). Units SI. Where a value is not published it is
# Saurian's scaled to RABBIT (leg L = 0.8 m against 0.37 m, weight 314 N
# against 52 N): lengths by L, speeds by sqrt(g L), rates by sqrt(g / L),
# forces by the weight; each such value says so.
name: rabbit
urdf: rabbit.urdf
joints:
  hip_x: base_x
  hip_z: base_z
  torso_pitch: base_pitch
  left_hip: q1_left
  right_hip: q1_right
  left_knee: q2_left
  right_knee: q2_right
links:
  boom: boom
  torso: torso
  left_thigh: left_femur
  right_thigh: right_femur
  left_shin: left_tibia
  right_shin: right_tibia
  left_foot: left_toe
  right_foot: right_toe
# FROST's RABBIT example bounds the joint torques to ±100 N·m
# (example/rabbit/utils/setBounds.m) and designs with a friction coefficient
# of 0.6 (example/rabbit/domains/RightStance.m).
torque_limit_Nm: 100.0
friction_coefficient: 0.6
# Gear ratio 50 and rotor inertia 3.32e-4 kg·m² (Westervelt et al. 2007; the
# transmissions of FROST's URDF): each joint feels 0.83 kg·m² of rotor, more
# than any link's own inertia. The links' model (the URDF) leaves it out, as
# published models of the links do.
drives:
  gear_ratio: 50.0
  rotor_inertia_kg_m2: 3.32e-4
gait_design:
  # Saurian's 5 N scaled by the weight, rounded.
  min_normal_force_N: 30.0
  # Saurian's 0.02 m and 0.08 m scaled by L.
  clearance_m: 0.04
  max_swing_foot_height_m: 0.17
  # The same joint bounds as Saurian's, inside RABBIT's URDF limits.
  hip_bounds_rad: [-1.5, 1.5]
  knee_bounds_rad: [0.05, 2.3]
  # Saurian's 0.8 rad/s scaled by sqrt(g / L).
  min_theta_rate: 0.55
  # Saurian's 0.1 and 0.3 m/s scaled by sqrt(g L).
  min_foot_speed_mps: 0.15
  max_touchdown_speed_mps: 0.45
  # Saurian's 6 rad/s scaled by sqrt(g / L) is 4.1; 5 leaves room for the
  # post-impact rates the impact sets.
  max_joint_rate_radps: 5.0
  # Saurian's 0.13-0.20 m (0.35-0.54 L) scaled by L: 0.28-0.43 m. FROST's
  # RABBIT example walks 0.75 m/s in steps of 0.25-0.75 s (0.19-0.56 m).
  step_lengths_m: [0.28, 0.42]
  step_length_spacing_m: 0.02
fall:
  # Saurian's 0.2 m scaled by L.
  min_hip_height_m: 0.43
  max_torso_pitch_rad: 1.0
libraries:
  - name: rabbit
    file: rabbit.json
    description: the least torque effort per metre, designed by `saurian design-gaits --robot rabbit`
    surface_degree: 4
walk:
  library: rabbit
  step_length_m: 0.34
no_can_map_reason: >-
  RABBIT's drives are not CAN drives this project speaks to (it has no CAN map
  in its robot file)
