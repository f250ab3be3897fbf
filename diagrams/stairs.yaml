# Fig. 8b: discrete height changes, up then down (the paper's limit is
# ±10 mm). Pass: no fall over the 24 steps and the contact constraints.
# The contact constraints, in every scenario: after the first step, the
# stance foot loaded (F_v > 0) and sticking (|F_h/F_v| <= 0.95 μ) in single
# support, and each touchdown's impulse inside the same cone
# (saurian_drake.experiments.campaign.passed).
steps: 24
terrain: !Stairs
  start_x_m: 0.5
  steps:
    - {height_m: 0.01, length_m: 0.45}
    - {height_m: 0.01, length_m: 0.45}
    - {height_m: -0.01, length_m: 0.45}
    - {height_m: -0.01, length_m: 0.45}
