# One uniform slope from 0.5 m on (the base of
# `saurian campaign diagrams/campaigns/slopes.yaml`); level as shipped.
# Pass: no fall over the steps and the contact constraints.
steps: 20
terrain: !Slopes
  start_x_m: 0.5
  segments:
    - {angle_rad: 0.0, length_m: 5.0}
