# Hardware in the loop without hardware: the walking controller on the CAN
# hardware branch over python-can's in-process virtual interface, against
# the wire-level emulator (`saurian hardware diagrams/hil_virtual_can.yaml
# --emulate`). Two buses of two drives each, plus the boom node on the
# first, stay under the 70 % load ceiling at 1 kHz (about 52 % and 41 %
# nominal, 64 % and 50 % worst case); one bus of four would not.
steps: 10
terrain: !Flat {}
gait:
  step_length_m: 0.15
  initial_step_length_m: 0.15
  trajectory:
    tau_sl_s: 0.045
    k_tau_per_s: 5.0
  detector:
    # No foot sensors on the hardware branch: the exchange is found from
    # kinematics. A tight tolerance finds it at touchdown, as the direct
    # simulation's contact force does (1 mm finds it early and the gait
    # speeds up by about 13 %); 0.1 mm stays above the measurement's
    # quantization.
    height_tolerance_m: 0.0001
controller:
  roots: [-40, -50, -60, -65, -70, -75]
  period_s: 0.001
# The robot over CAN; `plant` (the defaults here) is the robot its
# emulator steps, and what `saurian walk` on this file simulates.
station: !CanHardware
  buses:
  - interface: virtual
    channel: saurian_left
    bitrate: 1000000
    drives: [h_l, k_l]
  - interface: virtual
    channel: saurian_right
    bitrate: 1000000
    drives: [h_r, k_r]
  boom:
    bus: 0
  watchdog:
    # The lockstep emulator answers once it has stepped the plant: wait
    # for it generously (wall clock); the timeouts count in the tick clock.
    reply_deadline_s: 0.05
    reply_timeout_s: 0.005
    boom_timeout_s: 0.01
  # As fast as the emulator answers.
  realtime_rate: 0.0
  capture_file: can.log
