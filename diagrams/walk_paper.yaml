# Nominal walking on level ground at the paper's operating point (Sec. 6.1):
# the `paper` gait library (every gait at 0.42 m/s), the paper's GPI roots,
# target step length 0.15 m, 20 support-leg exchanges.
# Pass: no fall, 0.42 m/s ± 3 %, the contact constraints, |λ(Φ)| < 1.
#
# The blend from the passive trend to the surfaces after each exchange lasts
# 1/k_tau s, a step of this gait 0.357 s (walk.yaml's 0.453 s): the longer
# the blend, the more of the step leaves the gait's orbit, and the slower the
# walk. Measured (saurian walk, 20 steps): k_tau 3, 5, 8, 12, 20 1/s walk at
# 0.386, 0.409, 0.415, 0.416, 0.416 m/s; 8 is where the gain levels off, the
# blend then 35 % of a step (walk.yaml's 0.2 s is 44 %), max |u| 4.70 N·m,
# no saturation (6.35, the same 44 %, touches the 5 N·m clamp).
# The library's ends are fragile either way (docs/gaits.md).
#
# tau_sl_s meets the paper's condition 5·τ_sl ≤ t_avg/2 (Sec. 5.3.1) on the
# `paper` library, whose mean step is 0.393 s: 5·0.035 = 0.175 s against
# 0.196 s. The paper's own 0.05 s (Sec. 6) breaks it with these gaits
# (0.250 s), and loading a scenario says so.
steps: 20
terrain: !Flat {}
gait:
  library: paper
  step_length_m: 0.15
  initial_step_length_m: 0.15
  trajectory:
    tau_sl_s: 0.035
    k_tau_per_s: 8.0
controller:
  roots: [-40, -50, -60, -65, -70, -75]
  period_s: 0.001
