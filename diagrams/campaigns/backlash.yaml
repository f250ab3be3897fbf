# How much backlash the physical robot takes (diagrams/physical.yaml: the
# AK80-9 class drives, compliant, with their own rate loop, the encoders,
# bus delay and noise, the boom, the links off the model; its controller
# and gaits set for backlash: the paper's gaits, the GPI's roots at 0.3 of
# the paper's), and how much with each torque reversal held at 0.2 N·m for
# 20 ms (`controller.reversal_torque_Nm`). Run with
#   saurian campaign diagrams/campaigns/backlash.yaml --workers 1 --output results/campaign_backlash
scenario: ../physical.yaml
steps: 12
bisections:
  - label: "backlash, physical.yaml (rad)"
    fields: [plant.actuators.backlash_rad]
    start: 0.0035
    limit: 0.01
    tolerance: 0.00025
  - label: "backlash, physical.yaml with the reversals' shaping (rad)"
    fields: [plant.actuators.backlash_rad]
    holding: {controller.reversal_torque_Nm: 0.2, controller.reversal_dwell_s: 0.02}
    start: 0.0
    limit: 0.01
    tolerance: 0.00025
