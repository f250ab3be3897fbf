# The physical robot (Sec. 6.5: "backlash, joint compliance, Coulomb
# friction, and parameter uncertainties", and the "persistent external
# disturbances of the central bar"): walk.yaml's 0.15 m steps on drives of
# the class the CAN interface speaks to (CubeMars AK80-9: MIT mode, ±18 N·m
# peak, 9 N·m rated, 9:1 single-stage planetary, the same class as the MIT
# Mini Cheetah actuator, 6:1), backlash included, links whose masses and
# inertias are off the controller's model, with the controller and the gaits
# set for backlashed drives (below: the paper's gaits, the GPI's roots at 0.3
# of the paper's).
# Pass: 20 steps at 0.15 m, no fall, the contact constraints (F_v > 0,
# |F_h/F_v| ≤ 0.6, |u| ≤ 5 N·m). `saurian walk diagrams/physical.yaml`;
# how much of each the controller takes: diagrams/campaigns/physical.yaml.
#
# Sources of the values:
# - rotor inertia and gear: the AK80-9 V3 datasheet's 579 g·cm² and 9:1,
#   as a public system-identification log quotes it (its source given as
#   https://www.cubemars.com/goods.php?id=982; the sheet itself was not
#   reachable here); another log takes 604 g·cm², the 607 recalled before
#   is within 5 % of both. So the joint feels 81 × 5.79e-5 = 4.69e-3
#   kg·m², more than the shin's own 3.2e-3 kg·m² about the knee. The same
#   public sources give the AK80-9's MIT ranges as ±12.5 rad, ±50 rad/s,
#   ±18 N·m (CubeMars manual p. 63, as a driver's tests quote it; the
#   CAN interface here scales with ±25.64 rad/s, `DriveRanges`), and its
#   rated and peak torque as 9 and 18 N·m (22 N·m for the V3.0 in one
#   table); no public source found here gives its backlash or stiffness;
# - friction: the vendor gives none; quasi-direct-drive actuators of this
#   class are identified at about 1 % of peak torque in Coulomb friction
#   (0.15 N·m here) and 0.01-0.02 N·m·s/rad viscous at the joint;
# - backlash: single-stage planetaries of this class have about 0.2° of
#   play (3.5 mrad, total; not from a datasheet of this drive);
# - stiffness: precision single-stage planetaries of 80 mm are rated about
#   5-7 N·m/arcmin, 20000 N·m/rad (a 5 N·m torque winds it 0.25 mrad); the
#   series damping no datasheet gives: 3 N·m·s/rad is a damping ratio of
#   0.16 (hip) to 0.24 (knee) of the rotor-link mode, an assumption;
# - sensing: the MIT protocol's own quantization (16-bit position over
#   ±12.5 rad: 0.38 mrad; 12-bit velocity over ±25.64 rad/s: 12.5 mrad/s;
#   12-bit torque over ±18 N·m: 8.8 mN·m), one control period of bus
#   delay, and noise of a magnetic encoder read through the gear;
# - the boom: a light tube whose mass felt at the hip is 0.15 kg, with
#   bearing friction of 0.15 N (a third of the paper's 0.4 N push).
steps: 20
terrain: !Flat {}
gait:
  step_length_m: 0.15
  initial_step_length_m: 0.15
  # The paper's gaits (0.42 m/s on the ideal robot), not walk.yaml's least
  # effort ones: on those, with everything below, the stance foot slides at
  # the friction cone (|F_h/F_v| 0.60, 20 steps at 0.24 m/s); on the paper's
  # the walk keeps |F_h/F_v| at 0.53-0.56 (noise seeds 0-2).
  library: paper
  trajectory:
    tau_sl_s: 0.035
    k_tau_per_s: 5.0
controller:
  # The paper's roots (-40 to -75) times 0.3; the sampled GPI is designed
  # for this station's loop delay, 1.125 ms (a plant step and the bus's
  # period; `saurian poles` on this file). The backlash is what limits them:
  # within the play the GPI's loop (five integrators: the plant's two, the
  # compensator's three net) is conditionally stable, the dead band lowers
  # its gain and the torques chatter between the limits, and the GPI's
  # stiffness goes with the roots squared. With the links off the model
  # below (`saurian walk`, 20 steps; max |F_h/F_v|, the cone at 0.6):
  # without backlash this robot walks at the paper's roots (0.41) and at
  # 0.6 of them (0.29); with 3.5 mrad at 0.3 of them (0.53, 0.55, 0.56 for
  # the noise's seeds 0-2), 0.35 (0.60), 0.4 (0.58), 0.5 and 0.6 (0.62).
  roots: [-12.0, -15.0, -18.0, -19.5, -21.0, -22.5]
  period_s: 0.001
  # No shaping of torque reversals (`reversal_torque_Nm`): at 0.2 N·m for
  # 20 ms, the time that torque takes to carry the rotor across the play,
  # it raises |F_h/F_v| to 0.58 on this walk.
  # The drives close their own rate loop (the MIT command's kd, at the
  # top of the AK80-9's kd field, 5 N·m·s/rad): each applies the GPI's
  # torque at the state the controller measured and resists any departure
  # from that rate within the period, at every plant step. Without it the
  # stance foot slides on the compliant, backlashed drive below (|F_h/F_v|
  # 0.61) and the walk falls at its 9th step.
  drive_damping_Nms_per_rad: 5.0
  # The controller's model knows its drives: their reflected inertia
  # (81 × 5.79e-5 kg·m², the datasheet's) and what the drive loop adds,
  # kd·(delay + T/2) = 5 × 1.5e-3 kg·m² (the loop holds the rate measured
  # one bus delay and half a period before, on average). Without the
  # rotors (0.0075) the stance foot slides (|F_h/F_v| 0.60); the unchanged
  # GPI takes up to about 3.0e-3 kg·m² unmodelled (the campaign's table).
  reflected_inertia_kg_m2: 0.01219
plant_config:
  # The transmission's resonance (about 320-510 Hz with the 20000 N·m/rad
  # mesh) needs a finer plant step than the control period: 0.125 ms, so
  # the drives' own loop also runs at 8 kHz (real drives run it faster).
  time_step: 0.000125
plant:
  # Parameter uncertainty (Sec. 6.5): the links as built against the
  # controller's model (which stays nominal, `controller.internal_model`),
  # assumed: the torso 10 % heavier and 20 % more inertia (its electronics
  # and cables), the thighs 5 % lighter and 10 % less, the shins 5 %
  # heavier and 15 % more (the knee drives' housings). How far each part
  # may be off, alone on the nominal walk: diagrams/campaigns/physical.yaml.
  model:
    torso: {mass: 1.1, inertia: 1.2}
    thigh: {mass: 0.95, inertia: 0.9}
    shin: {mass: 1.05, inertia: 1.15}
  actuators:
    rotor_inertia_kg_m2: 5.79e-5
    gear_ratio: 9.0
    viscous_Nms_per_rad: 0.015
    coulomb_Nm: 0.15
    coulomb_velocity_rad_per_s: 0.05
    stiffness_Nm_per_rad: 20000.0
    damping_Nms_per_rad: 3.0
    # Backlash (0.2°, 3.5 mrad) is what this drive class has. The paper's
    # controller on walk.yaml's gaits takes 0.56 mrad of it with the drive
    # loop (0.25 without; the campaign's table); this one takes 3.5, and how
    # much more: diagrams/campaigns/backlash.yaml.
    backlash_rad: 0.0035
    sensing:
      quantize_encoders: true
      quantize_torque: true
      delay_periods: 1
      position_noise_rad: 5.0e-5
      velocity_noise_rad_per_s: 0.02
      seed: 0
    boom:
      mass_kg: 0.15
      viscous_Ns_per_m: 0.1
      coulomb_N: 0.15
      coulomb_velocity_m_per_s: 0.01
