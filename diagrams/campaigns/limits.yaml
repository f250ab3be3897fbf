# The robustness limits of Sec. 6, searched by bisection (the paper: terrain
# height changes within ±10 mm, slopes ±3°, pushes of ±0.4 N, torque
# impulses of ±40 % of 5 N·m, masses at ±20 %). Run with
#   saurian campaign diagrams/campaigns/limits.yaml --output results/campaign
scenario: ../step.yaml
steps: 12
bisections:
  - {label: "step up (m)", fields: ["terrain.steps[0].height_m"], start: 0.0, limit: 0.04, tolerance: 0.002}
  - {label: "step down (m)", fields: ["terrain.steps[0].height_m"], start: 0.0, limit: -0.04, tolerance: 0.002}
  # The pushes and the steps together: a backward push slows the robot,
  # which then has less energy to climb; a forward push speeds it up.
  - label: "step up, pushed back 0.4 N (m)"
    fields: ["terrain.steps[0].height_m"]
    holding: {"disturbances.hip_force_N[0]": -0.4}
    start: 0.0
    limit: 0.04
    tolerance: 0.002
  - label: "step down, pushed forward 0.4 N (m)"
    fields: ["terrain.steps[0].height_m"]
    holding: {"disturbances.hip_force_N[0]": 0.4}
    start: 0.0
    limit: -0.04
    tolerance: 0.002
  - {label: "push forward (N)", fields: ["disturbances.hip_force_N[0]"], start: 0.0, limit: 3.0, tolerance: 0.025}
  - {label: "push backward (N)", fields: ["disturbances.hip_force_N[0]"], start: 0.0, limit: -3.0, tolerance: 0.025}
  - label: "mass scale up (-)"
    fields: [plant.model.torso.mass, plant.model.torso.inertia, plant.model.thigh.mass,
             plant.model.thigh.inertia, plant.model.shin.mass, plant.model.shin.inertia]
    start: 1.0
    limit: 2.0
    tolerance: 0.05
  - label: "mass scale down (-)"
    fields: [plant.model.torso.mass, plant.model.torso.inertia, plant.model.thigh.mass,
             plant.model.thigh.inertia, plant.model.shin.mass, plant.model.shin.inertia]
    start: 1.0
    limit: 0.4
    tolerance: 0.05
# Where the edge falls relative to the footholds matters as much as its
# height: the edge moved across one step length (nominal footholds at 0.45
# and 0.60 m) at ±10 mm, the paper's limit.
sweeps:
  - label: "edge position, 10 mm up (m)"
    fields: [terrain.start_x_m]
    values: [0.46, 0.48, 0.50, 0.52, 0.54, 0.56, 0.58, 0.60]
    holding: {"terrain.steps[0].height_m": 0.01}
  - label: "edge position, 10 mm down (m)"
    fields: [terrain.start_x_m]
    values: [0.46, 0.48, 0.50, 0.52, 0.54, 0.56, 0.58, 0.60]
    holding: {"terrain.steps[0].height_m": -0.01}
