"""The robot over CAN: the hardware branch of the station, in layers.

- `config`: the scenario's `hardware:` section (buses, drives, boom node,
  watchdog, capture, emulator faults);
- `protocol`: pure encode/decode of the MIT-mode and boom frames;
- `transport`: the python-can buses, send-all-then-collect, the safe stop;
- `interface`: the CanHardwareInterface LeafSystem and its watchdog;
- `timing`: the loop's wall-clock schedule, its record and the overrun rule;
- `signals`: SIGINT, SIGTERM and SIGHUP, deferred during the stop;
- `loopback`: buses between two processes of this machine (UDP, 127.0.0.1);
- `inline`: buses whose robot end answers in the host's process, at once;
- `station`: `MakeCanHardwareStation` and `hardware_session`;
- `emulator`: the drives and boom node on the far end, over the Drake plant;
- `emulated_plant`: the drives' torque law and the emulator's plant, in its
  thread or in a process of its own behind shared memory;
- `budget`: the bus load of a configuration;
- `commands`: `saurian hardware` and `saurian emulate`.
"""
