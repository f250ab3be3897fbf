# Hardware in the loop in real time, without hardware: the walking
# controller on the CAN hardware branch against the free-running emulator
# (its plant stepped at 1 kHz on its own wall clock, in a process of its
# own) with the real-robot watchdog: `saurian hardware
# diagrams/hil_realtime.yaml --emulate`. Each tick owns its 1 ms slot of the
# wall clock; replies are awaited 0.8 ms at most; more than 3 deadline
# misses in a row or a tick 5 ms late is a loop overrun. The two buses (two
# drives each, the boom on the first) are inline buses: the emulated drives
# answer in the host's thread as its frames are sent, like real drives that
# answer in their own hardware, while the plant steps in its own process
# behind shared memory. Over buses between processes (`saurian_loopback`,
# UDP on 127.0.0.1) each reply would wait for the emulator's CPU to wake,
# which on a virtual machine can be milliseconds late (docs/hardware.md).
steps: 20
terrain: !Flat {}
gait:
  step_length_m: 0.15
  initial_step_length_m: 0.15
  trajectory:
    tau_sl_s: 0.045
    k_tau_per_s: 5.0
  detector:
    # No foot sensors on the hardware branch: the exchange is found from
    # kinematics (see hil_virtual_can.yaml).
    height_tolerance_m: 0.0001
controller:
  # The paper's roots. Real drives answer a command with the state at its
  # arrival, so the loop's delay is two periods here against one in the
  # simulation (`saurian walk` on this file) or the lockstep emulator; the
  # sampled GPI is designed for each station's own (`saurian poles` on
  # this file), and so has the paper's roots as its poles on both. Five runs
  # of `saurian hardware diagrams/hil_realtime.yaml --emulate --steps 20`
  # on the 2-vCPU machine of docs/hardware.md, idle: 20 steps each, 0-2
  # deadline misses in about 9800 ticks (docs/hardware.md, the live view's
  # table).
  roots: [-40, -50, -60, -65, -70, -75]
  period_s: 0.001
# The robot over CAN; `plant` (the defaults here) is the robot its
# emulator steps, and what `saurian walk` on this file simulates.
station: !CanHardware
  buses:
  - interface: saurian_inline
    channel: "0"
    bitrate: 1000000
    drives: [h_l, k_l]
  - interface: saurian_inline
    channel: "1"
    bitrate: 1000000
    drives: [h_r, k_r]
  boom:
    bus: 0
  watchdog:
    # The real robot's: below the 1 ms period (wall clock).
    reply_deadline_s: 0.0008
    reply_timeout_s: 0.005
    boom_timeout_s: 0.01
    max_missed_ticks: 3
    max_lateness_s: 0.005
    stop_deadline_s: 0.02
  realtime_rate: 1.0
  # The loop preempts every normal process of the machine, on a CPU of its
  # own that polls instead of halting when idle (a halted vCPU of this VM
  # may wake milliseconds late); the emulator's plant on the other, which
  # is left to halt (with both vCPUs polling, this VM was held up to 14 ms).
  # Needs root (or an rtprio limit, without the polling): refused, the run
  # goes on with a warning, and misses deadlines.
  scheduling:
    fifo_priority: 50
    cpus: [0]
    poll_idle: true
  emulator:
    scheduling:
      fifo_priority: 50
      cpus: [1]
  capture_file: can.log
