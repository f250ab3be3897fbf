# Scaled from Saurian's diagrams/torque_impulse.yaml to RABBIT by dimensional analysis (mass m,
# leg L = 0.8 m against 0.37 m, g): lengths x2.16, forces by the weight x6.04, torques by
# m g L x13.1, times x1.47; angles and mass factors as they are. `saurian report --robot
# rabbit` walks it (docs/robots.md).
robot: rabbit
steps: 24
disturbances:
  impulses:
    - {after_step: 10, delay_s: 0.40, duration_s: 0.03, joint_torques_Nm: [26.0, 26.0, 26.0, 26.0]}
    - {after_step: 14, delay_s: 0.40, duration_s: 0.03, joint_torques_Nm: [-26.0, -26.0, -26.0, -26.0]}
