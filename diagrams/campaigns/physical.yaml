# The physical robot's imperfections (Sec. 6.5), each alone on the nominal
# walk with the unchanged controller: how much of each it takes
# (`plant.actuators`, see diagrams/physical.yaml for the values of an
# AK80-9 class robot). Run with
#   saurian campaign diagrams/campaigns/physical.yaml --output results/campaign_physical
# The rotor inertias are searched at gear ratio 1, so that the figure is the
# reflected inertia G²·J the joint feels (the AK80-9's: 4.69e-3 kg·m²).
scenario: ../walk.yaml
steps: 12
bisections:
  - label: "reflected rotor inertia, unmodelled (kg·m²)"
    fields: [plant.actuators.rotor_inertia_kg_m2]
    start: 0.0
    limit: 0.02
    tolerance: 0.0001
  - label: "reflected rotor inertia, in the controller's model (kg·m²)"
    fields: [plant.actuators.rotor_inertia_kg_m2, controller.reflected_inertia_kg_m2]
    start: 0.0
    limit: 0.1
    tolerance: 0.001
  - label: "Coulomb friction, v_s 0.5 rad/s (N·m)"
    fields: [plant.actuators.coulomb_Nm]
    holding: {plant.actuators.coulomb_velocity_rad_per_s: 0.5}
    start: 0.0
    limit: 1.5
    tolerance: 0.02
  - label: "viscous friction (N·m·s/rad)"
    fields: [plant.actuators.viscous_Nms_per_rad]
    start: 0.0
    limit: 2.0
    tolerance: 0.01
  # The sampled GPI is designed for the loop's delay (one plant step and
  # these whole periods; it holds 8 periods of its commands).
  - label: "measurement delay (control periods of 1 ms)"
    fields: [plant.actuators.sensing.delay_periods]
    start: 0
    limit: 4
    tolerance: 1
  - label: "position noise, joints and torso (rad)"
    fields: [plant.actuators.sensing.position_noise_rad]
    start: 0.0
    limit: 0.02
    tolerance: 0.0002
  - label: "velocity noise, joints and torso (rad/s)"
    fields: [plant.actuators.sensing.velocity_noise_rad_per_s]
    start: 0.0
    limit: 2.0
    tolerance: 0.02
  - label: "boom mass at the hip (kg)"
    fields: [plant.actuators.boom.mass_kg]
    start: 0.0
    limit: 3.0
    tolerance: 0.05
  - label: "boom Coulomb friction (N)"
    fields: [plant.actuators.boom.coulomb_N]
    start: 0.0
    limit: 3.0
    tolerance: 0.025
  - label: "boom viscous friction (N·s/m)"
    fields: [plant.actuators.boom.viscous_Ns_per_m]
    start: 0.0
    limit: 10.0
    tolerance: 0.05
# Parameter uncertainty (Sec. 6.5): one part's mass and rotational inertia
# off the controller's model, which stays nominal (both legs alike).
  - label: "torso mass and inertia, off the model (scale)"
    fields: [plant.model.torso.mass, plant.model.torso.inertia]
    start: 1.0
    limit: 4.0
    tolerance: 0.05
  - label: "torso mass and inertia, off the model, down (scale)"
    fields: [plant.model.torso.mass, plant.model.torso.inertia]
    start: 1.0
    limit: 0.1
    tolerance: 0.05
  - label: "thigh mass and inertia, off the model (scale)"
    fields: [plant.model.thigh.mass, plant.model.thigh.inertia]
    start: 1.0
    limit: 4.0
    tolerance: 0.05
  - label: "thigh mass and inertia, off the model, down (scale)"
    fields: [plant.model.thigh.mass, plant.model.thigh.inertia]
    start: 1.0
    limit: 0.1
    tolerance: 0.05
  - label: "shin mass and inertia, off the model (scale)"
    fields: [plant.model.shin.mass, plant.model.shin.inertia]
    start: 1.0
    limit: 4.0
    tolerance: 0.05
  - label: "shin mass and inertia, off the model, down (scale)"
    fields: [plant.model.shin.mass, plant.model.shin.inertia]
    start: 1.0
    limit: 0.1
    tolerance: 0.05
# A stiff drive (20000 N·m/rad, the class of precision planetaries of
# 80 mm) rings at about 510 Hz, which the plant resolves only at a finer
# step (0.125 ms; the walk itself is unchanged there): how little series
# damping, how soft a spring (at that damping) and how much backlash it takes.
  - label: "series damping at 20000 N·m/rad, AK80-9 rotor, 0.125 ms step (N·m·s/rad)"
    fields: [plant.actuators.damping_Nms_per_rad]
    holding: {plant_config.time_step: 0.000125, plant.actuators.rotor_inertia_kg_m2: 5.79e-5,
              plant.actuators.gear_ratio: 9.0, controller.reflected_inertia_kg_m2: 4.69e-3,
              plant.actuators.stiffness_Nm_per_rad: 20000.0}
    start: 4.0
    limit: 0.0
    tolerance: 0.1
  - label: "series stiffness at 4 N·m·s/rad, AK80-9 rotor, 0.125 ms step (N·m/rad)"
    fields: [plant.actuators.stiffness_Nm_per_rad]
    holding: {plant_config.time_step: 0.000125, plant.actuators.rotor_inertia_kg_m2: 5.79e-5,
              plant.actuators.gear_ratio: 9.0, controller.reflected_inertia_kg_m2: 4.69e-3,
              plant.actuators.damping_Nms_per_rad: 4.0}
    start: 20000.0
    limit: 1000.0
    tolerance: 500.0
  - label: "backlash at 20000 N·m/rad and 4 N·m·s/rad, AK80-9 rotor, 0.125 ms step (rad)"
    fields: [plant.actuators.backlash_rad]
    holding: {plant_config.time_step: 0.000125, plant.actuators.rotor_inertia_kg_m2: 5.79e-5,
              plant.actuators.gear_ratio: 9.0, controller.reflected_inertia_kg_m2: 4.69e-3,
              plant.actuators.stiffness_Nm_per_rad: 20000.0, plant.actuators.damping_Nms_per_rad: 4.0}
    start: 0.0
    limit: 0.004
    tolerance: 0.0001
# With the drives' own rate loop (the MIT command's kd, 5 N·m·s/rad, at
# each plant step; `controller.drive_damping_Nms_per_rad`), the controller's
# model adding the rotors and the loop's kd·T/2 (no bus delay here):
# 4.69e-3 + 2.5e-3 kg·m².
  - label: "series damping at 20000 N·m/rad with the drive loop (kd 5), 0.125 ms step (N·m·s/rad)"
    fields: [plant.actuators.damping_Nms_per_rad]
    holding: {plant_config.time_step: 0.000125, plant.actuators.rotor_inertia_kg_m2: 5.79e-5,
              plant.actuators.gear_ratio: 9.0, controller.reflected_inertia_kg_m2: 7.19e-3,
              controller.drive_damping_Nms_per_rad: 5.0,
              plant.actuators.stiffness_Nm_per_rad: 20000.0}
    start: 4.0
    limit: 0.0
    tolerance: 0.1
  - label: "backlash at 20000 N·m/rad, 3 N·m·s/rad, with the drive loop (kd 5), 0.125 ms step (rad)"
    fields: [plant.actuators.backlash_rad]
    holding: {plant_config.time_step: 0.000125, plant.actuators.rotor_inertia_kg_m2: 5.79e-5,
              plant.actuators.gear_ratio: 9.0, controller.reflected_inertia_kg_m2: 7.19e-3,
              controller.drive_damping_Nms_per_rad: 5.0,
              plant.actuators.stiffness_Nm_per_rad: 20000.0, plant.actuators.damping_Nms_per_rad: 3.0}
    start: 0.0
    limit: 0.004
    tolerance: 0.0001
# Switches, and what a compliant or backlashed drive does: with the AK80-9's
# rotor (known to the controller), the stiffness up to what the explicit
# spring allows at the 1 ms step (about 480 N·m/rad), and the backlash with a 400 N·m/rad mesh.
sweeps:
  - label: "the drive loop's kd at 20000 N·m/rad, 3 N·m·s/rad, 3.5 mrad backlash, 0.125 ms step (N·m·s/rad)"
    fields: [controller.drive_damping_Nms_per_rad]
    values: [0, 2, 5]
    holding: {plant_config.time_step: 0.000125, plant.actuators.rotor_inertia_kg_m2: 5.79e-5,
              plant.actuators.gear_ratio: 9.0, controller.reflected_inertia_kg_m2: 7.19e-3,
              plant.actuators.stiffness_Nm_per_rad: 20000.0, plant.actuators.damping_Nms_per_rad: 3.0,
              plant.actuators.backlash_rad: 0.0035}
  - label: "MIT protocol quantization of encoders and torque (off, on)"
    fields: [plant.actuators.sensing.quantize_encoders, plant.actuators.sensing.quantize_torque]
    values: [0, 1]
  - label: "series stiffness, AK80-9 rotor (N·m/rad)"
    fields: [plant.actuators.stiffness_Nm_per_rad]
    values: [50, 100, 200, 400]
    holding: {plant.actuators.rotor_inertia_kg_m2: 5.79e-5, plant.actuators.gear_ratio: 9.0,
              controller.reflected_inertia_kg_m2: 4.69e-3, plant.actuators.damping_Nms_per_rad: 0.1}
  - label: "backlash, AK80-9 rotor, 400 N·m/rad mesh (rad)"
    fields: [plant.actuators.backlash_rad]
    values: [0.0005, 0.001, 0.002, 0.0035]
    holding: {plant.actuators.rotor_inertia_kg_m2: 5.79e-5, plant.actuators.gear_ratio: 9.0,
              controller.reflected_inertia_kg_m2: 4.69e-3, plant.actuators.stiffness_Nm_per_rad: 400.0,
              plant.actuators.damping_Nms_per_rad: 0.1}
