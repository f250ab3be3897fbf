# The robot dropped from 5 cm onto level ground in a standing posture, feet
# apart, the joints held by a saturated PD (|u| <= 5 N·m).
# Pass: it comes to rest on both feet, foot penetration below 2 mm, no other
# link on the ground. With `saurian simulate --limp` it collapses instead.
duration_s: 2.0
initial:
  clearance_m: 0.05
  torso_pitch_rad: 0.0
  joints_rad: [-0.3, 0.3, 0.1, 0.1]   # [h_l, h_r, k_l, k_r]: left leg forward
joint_hold:
  kp_Nm_per_rad: 40.0
  kd_Nms_per_rad: 1.0
