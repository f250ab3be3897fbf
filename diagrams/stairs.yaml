# Fig. 8b: discrete height changes, up then down (the paper's limit is
# ±10 mm). Pass: no fall over the 24 steps and the contact constraints.
steps: 24
terrain: !Stairs
  start_x_m: 0.5
  steps:
    - {height_m: 0.01, length_m: 0.45}
    - {height_m: 0.01, length_m: 0.45}
    - {height_m: -0.01, length_m: 0.45}
    - {height_m: -0.01, length_m: 0.45}
