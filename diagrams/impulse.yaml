# One torque impulse on every joint, 0.02 s long, after six steps (the base
# of `saurian campaign diagrams/campaigns/impulses.yaml`: its magnitude and
# its phase within the step are searched there).
# Pass: no fall over the steps and the contact constraints.
steps: 14
disturbances:
  impulses:
    - {after_step: 6, delay_s: 0.27, duration_s: 0.02, joint_torques_Nm: [2.0, 2.0, 2.0, 2.0]}
