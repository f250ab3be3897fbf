# Saurian: the paper's five-link planar biped on a boom (Table 1 of the
# paper; docs/conventions.md). `saurian_drake.load_robot("saurian")` reads
# this file (a RobotFile, loaded with yaml_load_typed); the URDF beside it is
# in the project's conventions. Units SI.
name: saurian
urdf: saurian.urdf
# Its walks report the paper's figures (Sec. 6.1) beside theirs.
is_the_papers: true
joints:
  hip_x: hip_x
  hip_z: hip_z
  torso_pitch: torso_pitch
  left_hip: left_hip
  right_hip: right_hip
  left_knee: left_knee
  right_knee: right_knee
links:
  boom: boom
  torso: torso
  left_thigh: left_thigh
  right_thigh: right_thigh
  left_shin: left_shin
  right_shin: right_shin
  left_foot: left_foot
  right_foot: right_foot
# The nominal gearmotor torque, eq. (52), and the friction coefficient of
# eq. (51), as the paper designs its gaits with them.
torque_limit_Nm: 5.0
friction_coefficient: 0.6
# The drives of the class the CAN interface speaks to, CubeMars AK80-9 (9:1,
# rotor 579 g·cm²: diagrams/physical.yaml gives the sources). The nominal
# robot's model, as the paper's, leaves them out; a scenario adds them with
# `plant.actuators` and the controller with `reflected_inertia_kg_m2`.
drives:
  gear_ratio: 9.0
  rotor_inertia_kg_m2: 5.79e-5
# The bounds of the gait design (docs/gaits.md argues each).
gait_design:
  min_normal_force_N: 5.0
  clearance_m: 0.02
  max_swing_foot_height_m: 0.08
  hip_bounds_rad: [-1.5, 1.5]
  knee_bounds_rad: [0.05, 2.3]
  min_theta_rate: 0.8
  min_foot_speed_mps: 0.1
  max_touchdown_speed_mps: 0.3
  max_joint_rate_radps: 6.0
  # The paper's range of step lengths (Sec. 5.1).
  step_lengths_m: [0.13, 0.20]
  step_length_spacing_m: 0.01
fall:
  min_hip_height_m: 0.2
  max_torso_pitch_rad: 1.0
libraries:
  - name: efficient
    file: efficient.json
    description: the least torque effort per metre (0.31-0.37 m/s)
    surface_degree: 4
  - name: paper
    file: paper.json
    description: every gait at the paper's 0.42 m/s (Sec. 6.1)
    speed_target_mps: 0.42
    surface_degree: 7
walk:
  library: efficient
  step_length_m: 0.15
# Saurian over CAN (`saurian hardware`): its drives' ids and limits, the
# drives of a `station: !CanHardware {...}` that names none.
can_map: can.yaml
