# The robustness limits of Sec. 6, searched by bisection (the paper: terrain
# height changes within ±10 mm, slopes ±3°, pushes of ±0.4 N, torque
# impulses of ±40 % of 5 N·m, masses at ±20 %). Run with
#   saurian campaign diagrams/campaigns/limits.yaml --output results/campaign
scenario: ../step.yaml
steps: 12
bisections:
  - {label: "step up (m)", fields: ["terrain.steps[0].height_m"], start: 0.0, limit: 0.04, tolerance: 0.002}
  - {label: "step down (m)", fields: ["terrain.steps[0].height_m"], start: 0.0, limit: -0.04, tolerance: 0.002}
  - {label: "push forward (N)", fields: ["disturbances.hip_force_N[0]"], start: 0.0, limit: 3.0, tolerance: 0.1}
  - {label: "push backward (N)", fields: ["disturbances.hip_force_N[0]"], start: 0.0, limit: -3.0, tolerance: 0.1}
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
