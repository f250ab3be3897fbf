# One discrete change of the ground's height (the base of the campaign
# `saurian campaign diagrams/campaigns/limits.yaml`). The edge is at 0.53 m,
# midway between two nominal footholds (0.45 m and 0.60 m), so a bisection
# on the height measures the height, not a foot landing on the edge; the
# campaign's edge-position sweeps cover the other placements.
# Pass: no fall over the steps and the contact constraints.
steps: 12
terrain: !Stairs
  start_x_m: 0.53
  steps:
    - {height_m: 0.0, length_m: 5.0}
