# Sec. 6.2, Fig. 8a: uphill +3°, flat, downhill -3° in one walk, with the
# gaits designed for level ground.
# Pass: no fall over the 24 steps and the contact constraints.
steps: 24
terrain: !Slopes
  start_x_m: 0.4
  segments:
    - {angle_rad: 0.05236, length_m: 1.0}    # +3° uphill
    - {angle_rad: 0.0, length_m: 0.6}        # flat
    - {angle_rad: -0.05236, length_m: 1.0}   # -3° downhill
