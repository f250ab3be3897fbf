# Scaled from Saurian's diagrams/everything.yaml to RABBIT by dimensional analysis (mass m,
# leg L = 0.8 m against 0.37 m, g): lengths x2.16, forces by the weight x6.04, torques by
# m g L x13.1, times x1.47; angles and mass factors as they are. `saurian report --robot
# rabbit` walks it (docs/robots.md).
robot: rabbit
steps: 32
terrain: !Slopes
  start_x_m: 1.08
  segments:
    - {angle_rad: 0.05236, length_m: 1.3}                    # +3° uphill
    - {angle_rad: 0.0, length_m: 0.97}
    - {angle_rad: -0.05236, length_m: 1.3}                   # -3° downhill
    - {angle_rad: 0.0, length_m: 0.97}
    - {height_m: 0.0216, angle_rad: 0.0, length_m: 0.97}     # 22 mm up
    - {height_m: 0.0216, angle_rad: 0.0, length_m: 0.97}     # 22 mm up
    - {height_m: -0.0216, angle_rad: 0.0, length_m: 0.97}    # 22 mm down
    - {height_m: -0.0216, angle_rad: 0.0, length_m: 0.97}    # 22 mm down
disturbances:
  hip_force_N: [2.4, 0.0]
  impulses:
    - {after_step: 10, delay_s: 0.40, duration_s: 0.03, joint_torques_Nm: [26.0, 26.0, 26.0, 26.0]}
plant:
  model:
    torso: {mass: 1.2, inertia: 1.2}
    thigh: {mass: 1.2, inertia: 1.2}
    shin: {mass: 1.2, inertia: 1.2}
