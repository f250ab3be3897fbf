# One discrete change of the ground's height, 0.6 m ahead (the base of the
# step-height campaign: `saurian campaign diagrams/campaign_limits.yaml`).
# Pass: no fall over the steps and the contact constraints.
steps: 12
terrain: !Stairs
  start_x_m: 0.6
  steps:
    - {height_m: 0.0, length_m: 5.0}
