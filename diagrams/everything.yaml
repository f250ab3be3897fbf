# All of Sec. 6 at once: slopes of ±3° and 10 mm steps, a persistent
# backward push of 0.4 N, torque impulses after ten steps, and masses at
# 120 % with the controller's model nominal.
# Pass: no fall over the 24 steps and the contact constraints.
steps: 24
terrain: !Stairs
  start_x_m: 0.5
  steps:
    - {height_m: 0.01, length_m: 0.45}
    - {height_m: -0.01, length_m: 0.45}
    - {height_m: -0.01, length_m: 0.45}
    - {height_m: 0.01, length_m: 0.45}
disturbances:
  hip_force_N: [-0.4, 0.0]
  impulses:
    - {after_step: 10, delay_s: 0.27, duration_s: 0.02, joint_torques_Nm: [2.0, 2.0, 2.0, 2.0]}
plant:
  model:
    torso: {mass: 1.2, inertia: 1.2}
    thigh: {mass: 1.2, inertia: 1.2}
    shin: {mass: 1.2, inertia: 1.2}
