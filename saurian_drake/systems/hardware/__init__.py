"""The robot over CAN: the hardware branch of the station, in layers.

- `config`: the scenario's `station: !CanHardware {...}` (buses, drives,
  boom node, watchdog, capture, emulator faults);
- `protocol`: pure encode/decode of the MIT-mode and boom frames;
- `transport`: the python-can buses, send-all-then-collect, the safe stop;
- `interface`: the CanHardwareInterface LeafSystem and its watchdog;
- `timing`: the loop's wall-clock schedule, its record and the overrun rule;
- `signals`: SIGINT, SIGTERM and SIGHUP, deferred during the stop;
- `loopback`: buses between two processes of this machine (UDP, 127.0.0.1);
- `inline`: buses whose robot end answers in the host's process, at once;
- `station`: `MakeCanHardwareStation` and `hardware_session`;
- `budget`: the bus load of a configuration;
- `snapshot`: the loop's ticks in shared memory, and the stop flag, for a
  live view in another process (`saurian_drake.experiments.live_view`).

The robot's far end, for runs without one, is `saurian_drake.systems.emulator`;
the commands are `saurian_drake.cli.hardware`.
"""
