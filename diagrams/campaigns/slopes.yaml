# The steepest uniform slope, up and down, that the flat-ground gaits walk
# (the paper walks ±3°). Run with
#   saurian campaign diagrams/campaigns/slopes.yaml --output results/campaign_slopes
scenario: ../slope.yaml
steps: 20
bisections:
  - {label: "uphill (rad)", fields: ["terrain.segments[0].angle_rad"], start: 0.0, limit: 0.2, tolerance: 0.005}
  - {label: "downhill (rad)", fields: ["terrain.segments[0].angle_rad"], start: 0.0, limit: -0.2, tolerance: 0.005}
