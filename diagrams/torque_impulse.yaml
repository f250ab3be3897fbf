# Sec. 6.3, Figs. 9-10: after ten steps, torque impulses of ±40 % of 5 N·m
# (±2 N·m) for 0.02 s in mid-swing on every joint, then recovery.
# Pass: no fall over the 24 steps, the contact constraints, and the speed of
# the last steps back within 5 % of the speed before the impulses.
steps: 24
disturbances:
  impulses:
    - {after_step: 10, delay_s: 0.27, duration_s: 0.02, joint_torques_Nm: [2.0, 2.0, 2.0, 2.0]}
    - {after_step: 14, delay_s: 0.27, duration_s: 0.02, joint_torques_Nm: [-2.0, -2.0, -2.0, -2.0]}
