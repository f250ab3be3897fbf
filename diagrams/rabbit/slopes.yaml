# Scaled from Saurian's diagrams/slopes.yaml to RABBIT by dimensional analysis (mass m,
# leg L = 0.8 m against 0.37 m, g): lengths x2.16, forces by the weight x6.04, torques by
# m g L x13.1, times x1.47; angles and mass factors as they are. `saurian report --robot
# rabbit` walks it (docs/robots.md).
robot: rabbit
steps: 24
terrain: !Slopes
  start_x_m: 0.86
  segments:
    - {angle_rad: 0.05236, length_m: 2.16}    # +3° uphill
    - {angle_rad: 0.0, length_m: 1.3}         # flat
    - {angle_rad: -0.05236, length_m: 2.16}   # -3° downhill
