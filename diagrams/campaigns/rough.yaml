# Rough ground: eight seeds at ±5 mm, and the largest amplitude of seed 0.
# Run with
#   saurian campaign diagrams/campaigns/rough.yaml --output results/campaign_rough
scenario: ../rough.yaml
steps: 20
bisections:
  - {label: "roughness amplitude, seed 0 (m)", fields: [terrain.amplitude_m], start: 0.0, limit: 0.03, tolerance: 0.001}
sweeps:
  - label: "seed at ±5 mm (-)"
    fields: [terrain.seed]
    values: [0, 1, 2, 3, 4, 5, 6, 7]
