# Torque impulses (Sec. 6.3 applies ±40 % of 5 N·m, ±2 N·m, for 0.02 s in
# mid-swing): the largest magnitude on every joint at once, either sign, and
# the phase within the step (the delay after the exchange; a step lasts
# about 0.46 s) at ±2 N·m. Run with
#   saurian campaign diagrams/campaigns/impulses.yaml --output results/campaign_impulses
scenario: ../impulse.yaml
steps: 14
bisections:
  - label: "impulse + (N·m)"
    fields: ["disturbances.impulses[0].joint_torques_Nm[0]", "disturbances.impulses[0].joint_torques_Nm[1]",
             "disturbances.impulses[0].joint_torques_Nm[2]", "disturbances.impulses[0].joint_torques_Nm[3]"]
    start: 0.0
    limit: 5.0
    tolerance: 0.1
  - label: "impulse - (N·m)"
    fields: ["disturbances.impulses[0].joint_torques_Nm[0]", "disturbances.impulses[0].joint_torques_Nm[1]",
             "disturbances.impulses[0].joint_torques_Nm[2]", "disturbances.impulses[0].joint_torques_Nm[3]"]
    start: 0.0
    limit: -5.0
    tolerance: 0.1
sweeps:
  - label: "impulse +2 N·m, delay after the exchange (s)"
    fields: ["disturbances.impulses[0].delay_s"]
    values: [0.02, 0.08, 0.14, 0.2, 0.26, 0.32, 0.38]
  - label: "impulse -2 N·m, delay after the exchange (s)"
    fields: ["disturbances.impulses[0].delay_s"]
    values: [0.02, 0.08, 0.14, 0.2, 0.26, 0.32, 0.38]
    holding: {"disturbances.impulses[0].joint_torques_Nm[0]": -2.0, "disturbances.impulses[0].joint_torques_Nm[1]": -2.0,
              "disturbances.impulses[0].joint_torques_Nm[2]": -2.0, "disturbances.impulses[0].joint_torques_Nm[3]": -2.0}
