# Nominal walking on level ground (Sec. 6.1): the compound controller with
# the paper's GPI roots, target step length 0.15 m, 20 support-leg exchanges.
# Pass: no fall, the contact constraints, |λ(Φ)| < 1.
steps: 20
terrain: !Flat {}
gait:
  step_length_m: 0.15
  initial_step_length_m: 0.15
  trajectory:
    tau_sl_s: 0.045
    k_tau_per_s: 5.0
controller:
  roots: [-40, -50, -60, -65, -70, -75]
  period_s: 0.001
