# RABBIT walking on level ground: the same compound controller as Saurian's
# walk.yaml (the paper's GPI roots, the generator, the detector) on RABBIT's
# model and its `rabbit` gait library, target step length 0.34 m, 20
# support-leg exchanges. Everything the file does not name is RABBIT's
# (urdf/rabbit/robot.yaml: torque limit, friction, fall limits).
# Pass: no fall, the contact constraints, |λ(Φ)| < 1.
robot: rabbit
steps: 20
terrain: !Flat {}
gait:
  step_length_m: 0.34
  initial_step_length_m: 0.34
  trajectory:
    tau_sl_s: 0.05
    k_tau_per_s: 5.0
controller:
  roots: [-40, -50, -60, -65, -70, -75]
  period_s: 0.001
