# Saurian over CAN: its four MIT-mode drives (`saurian_drake.systems.hardware.config.Drive`),
# the `drives` of a `station: !CanHardware {...}` that names none. Joint limits are the
# URDF's (hips ±1.8 rad, knees [-0.1, 2.4] rad); the torque bound is eq. (52)'s 5 N·m.
drives:
  - {joint: h_l, drive_id: 1, limits_rad: [-1.8, 1.8], max_torque_Nm: 5.0}
  - {joint: h_r, drive_id: 2, limits_rad: [-1.8, 1.8], max_torque_Nm: 5.0}
  - {joint: k_l, drive_id: 3, limits_rad: [-0.1, 2.4], max_torque_Nm: 5.0}
  - {joint: k_r, drive_id: 4, limits_rad: [-0.1, 2.4], max_torque_Nm: 5.0}
