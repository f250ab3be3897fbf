# All of Sec. 6 in one walk: slopes of +3° and -3°, then 10 mm steps up and
# down (Fig. 8), a persistent forward push of 0.4 N on the hip (Fig. 9),
# torque impulses of 40 % of 5 N·m after ten steps (Figs. 9-10), and masses
# at 120 % with the controller's model nominal (Fig. 11).
# Pass: no fall over the 32 steps and the contact constraints.
# (With the backward push instead, the slowed robot cannot climb a 10 mm
# step: see `saurian campaign diagrams/campaigns/limits.yaml`.)
steps: 32
terrain: !Slopes
  start_x_m: 0.5
  segments:
    - {angle_rad: 0.05236, length_m: 0.6}                   # +3° uphill
    - {angle_rad: 0.0, length_m: 0.45}
    - {angle_rad: -0.05236, length_m: 0.6}                  # -3° downhill
    - {angle_rad: 0.0, length_m: 0.45}
    - {height_m: 0.01, angle_rad: 0.0, length_m: 0.45}      # 10 mm up
    - {height_m: 0.01, angle_rad: 0.0, length_m: 0.45}      # 10 mm up
    - {height_m: -0.01, angle_rad: 0.0, length_m: 0.45}     # 10 mm down
    - {height_m: -0.01, angle_rad: 0.0, length_m: 0.45}     # 10 mm down
disturbances:
  hip_force_N: [0.4, 0.0]
  impulses:
    - {after_step: 10, delay_s: 0.27, duration_s: 0.02, joint_torques_Nm: [2.0, 2.0, 2.0, 2.0]}
plant:
  model:
    torso: {mass: 1.2, inertia: 1.2}
    thigh: {mass: 1.2, inertia: 1.2}
    shin: {mass: 1.2, inertia: 1.2}
