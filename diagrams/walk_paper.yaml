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
# tau_sl_s breaks the paper's condition 5·τ_sl ≤ t_avg/2 (Sec. 5.3.1) and
# loading this file warns: 5·0.05 = 0.250 s against 0.196 s, half the mean
# step of the `paper` library (0.393 s; 0.179 s for this 0.15 m gait, 0.182 s
# for the walk's measured 0.365 s steps). 0.05 is the paper's own value
# (Sec. 6) with these same gaits, so the paper breaks it too. With a constant
# target sl_r only settles the reset law's (sl_d⁺)* back to 0.15 m, and the
# breach costs nothing measured (saurian walk, 20 steps, before issue 24's
# controller): τ_sl 0.05, 0.035, 0.03 s walk at 0.415 m/s, max |u| 4.70,
# 4.73, 4.73 N·m, min F_v 25.1, 25.0, 25.1 N, |λ(Φ)| 0.66. It is kept because
# `saurian report --library paper` runs every experiment with this file's
# generator and those were not rerun at 0.035 s (the value that meets it).
steps: 20
terrain: !Flat {}
gait:
  library: paper
  step_length_m: 0.15
  initial_step_length_m: 0.15
  trajectory:
    tau_sl_s: 0.05
    k_tau_per_s: 8.0
controller:
  roots: [-40, -50, -60, -65, -70, -75]
  period_s: 0.001
