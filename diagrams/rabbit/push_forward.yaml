# Scaled from Saurian's diagrams/push_forward.yaml to RABBIT by dimensional analysis (mass m,
# leg L = 0.8 m against 0.37 m, g): lengths x2.16, forces by the weight x6.04, torques by
# m g L x13.1, times x1.47; angles and mass factors as they are. `saurian report --robot
# rabbit` walks it (docs/robots.md).
robot: rabbit
steps: 20
disturbances:
  hip_force_N: [2.4, 0.0]
