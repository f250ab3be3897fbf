# Nominal walking on the paper's own model: pinned dynamics with rigid
# impacts (no contact compliance), the same controller. Compare with
# walk.yaml to separate controller effects from contact effects.
steps: 20
station: !Rigid {}
gait:
  step_length_m: 0.15
  initial_step_length_m: 0.15
