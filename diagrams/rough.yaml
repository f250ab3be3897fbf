# Seeded rough ground from 0.5 m on: heights uniform within ±5 mm every
# 0.1 m (the base of `saurian campaign diagrams/campaigns/rough.yaml`).
# Pass: no fall over the steps and the contact constraints.
steps: 20
terrain: !Rough
  seed: 0
  amplitude_m: 0.005
  segment_length_m: 0.1
  start_x_m: 0.5
  length_m: 5.0
