# Sec. 6.3, Fig. 9: a persistent 0.4 N force on the hip against the walking
# direction (the paper: 0.20 m/s against 0.42 m/s nominal).
# Pass: no fall over the 20 steps and the contact constraints.
steps: 20
disturbances:
  hip_force_N: [-0.4, 0.0]
