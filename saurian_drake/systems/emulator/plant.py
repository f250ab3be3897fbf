"""The emulator's plant: the drives' torque law and the simulated station.

`EmulatedDrive` is one drive's firmware state and its torque law; `Plant`
the Drake station the emulator steps (its contact plant), from the walk's
initial state or a given one. `PlantProcess` steps that plant in
a process of its own on its own wall clock, behind shared memory: the
emulator in the host's process (inline buses, `hardware.inline`) writes each
drive's latest command there and reads the plant's newest state, and neither
waits for the other (a late wake of the plant's CPU makes it step late, not
the drives answer late).

The plant process holds still until released (every drive has had a torque
command in motor mode), then takes its k-th step in the k-th slot
[t0 + k·T, t0 + (k + 1)·T) of its own clock (`clock.SlotClock`, T the slot;
t0 is a tenth of a slot before the host's release, then follows the host's
phase slowly, so that each slot keeps opening a tenth of a slot before the
host's commands of a tick have come, as a drive's clock synchronised to its
master's would): as soon as every drive has had a command since the step
before, at mid-slot otherwise, as the emulator's own plant thread does,
under the torques of the drives' latest commands (the law of
`model.drives` evaluated at each step, from the state before it). Late, it
steps at once until it has caught up (more than `MAX_CATCH_UP_S` late, it
gives up the lost steps). A plant
that fails (the contact solver gives up) stops; the emulator then sends no
more boom frames, and the host's watchdog sees it.
"""

import dataclasses
import gc
import logging
import multiprocessing
import os
import signal
import time
from multiprocessing import shared_memory

import numpy as np
from pydrake.systems.analysis import Simulator

from saurian_drake.gaits.library import load_library
from saurian_drake.model.drives import MitCommand, mit_torque
from saurian_drake.systems.emulator.clock import SlotClock
from saurian_drake.systems.hardware import scheduling
from saurian_drake.systems.hardware.config import JOINTS, bus_of, drive_of
from saurian_drake.systems.hardware.protocol import JointScale
from saurian_drake.systems.initial import initial_walking_state
from saurian_drake.systems.station import MakeSaurianStation, set_station_state

log = logging.getLogger(__name__)

# A free-running plant more than this late (s) gives up catching up.
MAX_CATCH_UP_S = 0.05
# The plant's process checks this often (s) whether its commands have come.
_NAP_S = 1e-4
# Its slots open this share of a slot before the host's commands come.
_LEAD = 0.1
# Each commanded step moves its clock this share of the commands' phase
# error, at most _MAX_SHIFT of a slot.
_GAIN, _MAX_SHIFT = 0.05, 0.05


class EmulatedDrive:
    """One drive's firmware state.

    With `rate_loop_in_plant` (the scenario's `controller.drive_damping_Nms_per_rad`
    > 0) the plant the emulator steps models the drive's own rate loop
    (`systems.actuators`: kd·(q̇ at the tick - q̇ of the motor) at every
    plant step, kd the scenario's), and the drive applies the rest of the
    MIT law here: its command's kd term would otherwise act twice.
    """

    def __init__(self, joint: str, config, *, rate_loop_in_plant: bool = False):
        self.joint = joint
        self.rate_loop_in_plant = rate_loop_in_plant
        self.index = JOINTS.index(joint)
        self.scale = JointScale(drive_of(config, joint))
        self.drive_id = self.scale.drive.drive_id
        self.bus = bus_of(config, joint)
        self.motor_mode = False
        self.commanded = False  # a torque command came in motor mode
        self.zero_rad = 0.0  # motor position taken as zero by "set zero"
        self.command = MitCommand()
        self.torque_Nm = 0.0  # motor side, applied over the last step

    def motor_state(self, x) -> tuple[float, float]:
        """Motor-side position (from its zero) and velocity in the station's state x."""
        p = self.scale.motor_position(x[3 + self.index]) - self.zero_rad
        return p, self.scale.motor_velocity(x[10 + self.index])

    def motor_torque(self, p: float, v: float) -> float:
        """The MIT law at motor position p and velocity v (motor side, N·m);
        none out of motor mode."""
        if not self.motor_mode:
            return 0.0
        command = self.command
        if self.rate_loop_in_plant:  # the plant applies the kd term, every plant step
            command = dataclasses.replace(command, kd_Nms_per_rad=0.0)
        return mit_torque(command, p, v, self.scale.drive.ranges.torque_Nm)


class Plant:
    """The simulated station the emulator steps, with its ports at hand."""

    def __init__(self, scenario, initial_state=None):
        self.period_s = scenario.controller.period_s
        # The station models the drives' own rate loop (see EmulatedDrive).
        self.rate_loop = scenario.controller.drive_damping_Nms_per_rad > 0
        self.station = MakeSaurianStation(scenario.simulated())
        self.simulator = Simulator(self.station)
        self.context = self.simulator.get_mutable_context()
        q, v = (
            initial_state
            if initial_state is not None
            else initial_walking_state(
                scenario, load_library(scenario.gait.library, scenario.robot)
            )
        )
        set_station_state(self.station, self.context, np.asarray(q), np.asarray(v))
        self.station.GetInputPort("hip_force").FixValue(
            self.context, np.asarray(scenario.disturbances.hip_force_N)
        )
        self._actuation = self.station.GetInputPort("actuation")
        self._actuation.FixValue(self.context, np.zeros(4))
        self._state = self.station.GetOutputPort("measured_state")
        self.simulator.Initialize()

    @property
    def time_s(self) -> float:
        return self.context.get_time()

    def state(self) -> np.ndarray:
        """The measured state (14), a copy."""
        return self._state.Eval(self.context).copy()

    def warm_up(self) -> None:
        """Two steps from the current state, then back to it: a process's first
        steps cost milliseconds (Drake's caches, the solver's first
        allocations), paid here rather than on the wall clock."""
        saved = self.context.Clone()
        for _ in range(2):
            self.advance(np.zeros(4))
        self.context.SetTimeStateAndParametersFrom(saved)
        self.simulator.Initialize()

    def advance(self, torques) -> None:
        """One control period under the joint torques (raises RuntimeError
        when the contact solver fails)."""
        self._actuation.FixValue(self.context, torques)
        self.simulator.AdvanceTo(self.context.get_time() + self.period_s)


def joint_torques(drives, x, *, stopped=()) -> np.ndarray:
    """The joint torques the drives apply over the next step from state x;
    sets each drive's `torque_Nm` (a drive in `stopped` applies none)."""
    torques = np.zeros(4)
    for drive in drives:
        drive.torque_Nm = 0.0 if drive in stopped else drive.motor_torque(*drive.motor_state(x))
        torques[drive.index] = drive.scale.joint_torque(drive.torque_Nm)
    return torques


# The shared memory, float64 values. The plant's block: the number of the
# newest state it published, then two slots (that state in the slot of its
# number's parity), each its time, steps, whether it failed, the state (14)
# and each drive's motor torque (4): a reader never waits for the writer (on
# one CPU, a reader of higher priority waiting for a half-written slot would
# wait until the kernel's real-time throttling stopped it). The host's block:
# a sequence number (odd while it writes), when it released the plant
# (monotonic, 0: not yet), whether it asks it to end and when its latest
# torque command came (monotonic), then per drive (in
# JOINTS order) whether it applies its command, the command's kp, kd,
# position, velocity and torque, its zero (motor side), and how many torque
# commands it has had. A read of it that finds a write under way gives up
# after a few tries: the plant may have preempted the host mid-write.
_PUBLISHED = 0
_STATE = 3 + 14 + len(JOINTS)
_STATE_X, _STATE_TORQUES = slice(3, 17), slice(17, _STATE)  # within a slot
_SLOTS = 1
_COMMAND_SEQ = _SLOTS + 2 * _STATE
_RELEASED, _END, _COMMANDED_AT = _COMMAND_SEQ + 1, _COMMAND_SEQ + 2, _COMMAND_SEQ + 3
_DRIVES = _COMMAND_SEQ + 4
_PER_DRIVE = 8
_SIZE = _DRIVES + _PER_DRIVE * len(JOINTS)


def _publish(block: np.ndarray, state: np.ndarray) -> None:
    """Writes the plant's newest state into the slot its number's parity names."""
    number = block[_PUBLISHED] + 1
    start = _SLOTS + int(number % 2) * _STATE
    block[start : start + _STATE] = state
    block[_PUBLISHED] = number


def _newest(block: np.ndarray) -> np.ndarray:
    """A copy of the plant's newest state (never waits for a write)."""
    while True:
        number = block[_PUBLISHED]
        start = _SLOTS + int(number % 2) * _STATE
        state = block[start : start + _STATE].copy()
        if block[_PUBLISHED] == number:  # its slot was not written again meanwhile
            return state


def _write(block: np.ndarray, values: dict) -> None:
    """Writes the host's `values` (index -> value) under its sequence number."""
    block[_COMMAND_SEQ] += 1
    for index, value in values.items():
        block[index] = value
    block[_COMMAND_SEQ] += 1


def _read(block: np.ndarray, tries: int = 3) -> np.ndarray | None:
    """A consistent copy of when the latest command came, then the drives'
    commands (drive, field); None if the host was writing them each time."""
    for _ in range(tries):
        before = block[_COMMAND_SEQ]
        values = block[_COMMANDED_AT:_SIZE].copy()
        if before == block[_COMMAND_SEQ] and before % 2 == 0:
            return values
    return None


class Serving:
    """A process of its own (spawned) running `target(connection, *args)`,
    which sends ("ready", None) or ("error", why) once started and
    ("summary", value) when it ends; for the emulator's and the plant's
    processes. `what` names it in errors ("the plant's process")."""

    START_S = 120.0  # it gets this long to start
    END_S = 10.0  # and this long to end

    def __init__(self, target, args, *, name: str, what: str):
        self._what = what
        context = multiprocessing.get_context("spawn")
        self.connection, child = context.Pipe()
        self._process = context.Process(target=target, args=(child, *args), name=name, daemon=True)
        self._process.start()
        child.close()
        if not self.connection.poll(self.START_S):
            self.end()
            raise RuntimeError(f"{what} did not start in {self.START_S:g} s")
        status, detail = self.connection.recv()
        if status == "error":
            self.end()
            raise RuntimeError(f"{what} failed to start: {detail}")

    def summary(self, default=None):
        """Its summary (waiting up to END_S), then its end; `default` if none came."""
        try:
            if self.connection.poll(self.END_S):
                return self.connection.recv()[1]
        except (BrokenPipeError, EOFError):
            log.error("%s ended early (exit code %s)", self._what, self._process.exitcode)
        finally:
            self.end()
        return default

    def end(self) -> None:
        self._process.join(timeout=self.END_S)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join()
        self.connection.close()


class PlantProcess:
    """The plant in a process of its own (a context manager; see the module).

    `read()` gives its newest (time, steps, failed, x, motor torques);
    `command(drive, applied)` publishes a drive's latest command; `release()`
    lets it step. Its failure, if any, is `plant_failure` once it has ended.
    """

    def __init__(self, scenario, *, initial_state=None):
        self._arguments = (scenario, initial_state)
        self._memory = None
        self._block = None
        self._serving: Serving | None = None
        self.plant_failure: str | None = None

    def __enter__(self) -> "PlantProcess":
        self._memory = shared_memory.SharedMemory(create=True, size=8 * _SIZE)
        self._block = np.ndarray((_SIZE,), dtype=np.float64, buffer=self._memory.buf)
        self._block[:] = 0.0
        try:
            self._serving = Serving(
                _serve,
                (self._memory.name, *self._arguments),
                name="saurian-plant",
                what="the plant's process",
            )
        except RuntimeError:
            self._free()
            raise
        return self

    def read(self):
        state = _newest(self._block)
        return state[0], int(state[1]), bool(state[2]), state[_STATE_X], state[_STATE_TORQUES]

    def command(self, drive: EmulatedDrive, applied: bool, *, torque_command: bool) -> None:
        """Publishes the drive's state and latest command (`applied`: its
        torque counts; `torque_command`: the frame was one, not a special)."""
        c, block = drive.command, self._block
        first = _DRIVES + _PER_DRIVE * drive.index
        fields = [
            float(applied and drive.motor_mode),
            c.kp_Nm_per_rad,
            c.kd_Nms_per_rad,
            c.position_rad,
            c.velocity_rad_per_s,
            c.torque_Nm,
            drive.zero_rad,
            block[first + _PER_DRIVE - 1] + (1 if torque_command else 0),
        ]
        block[_COMMAND_SEQ] += 1  # as `_write` does, the fields in one slice
        block[first : first + _PER_DRIVE] = fields
        if torque_command:
            block[_COMMANDED_AT] = time.monotonic()
        block[_COMMAND_SEQ] += 1

    def release(self) -> None:
        if not self._block[_RELEASED]:
            _write(self._block, {_RELEASED: time.monotonic()})

    def __exit__(self, *exc) -> None:
        _write(self._block, {_END: 1.0})
        self.plant_failure = self._serving.summary()
        self._free()

    def _free(self) -> None:
        self._block = None
        self._memory.close()
        self._memory.unlink()


def _serve(connection, memory_name, scenario, initial_state) -> None:
    """The plant's process: steps it on its own clock until told to end."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the host ends it, after its stop
    try:
        plant = Plant(scenario, initial_state)
        plant.warm_up()
        memory = shared_memory.SharedMemory(name=memory_name)
    except Exception as e:  # reported to the parent, which raises it
        connection.send(("error", f"{type(e).__name__}: {e}"))
        return
    config = scenario.hardware
    wanted = config.emulator.scheduling
    for what in scheduling.place(wanted.fifo_priority, wanted.cpus)[1]:
        log.warning("hardware.emulator.scheduling: the OS refused %s", what)
    block = np.ndarray((_SIZE,), dtype=np.float64, buffer=memory.buf)
    clock = _PlantClock(plant, block, config)
    gc.freeze()  # what exists now lives for the run: no full collection scans it
    connection.send(("ready", None))
    failure = clock.run()
    connection.send(("summary", failure))
    del block, clock  # the memory closes once nothing views it
    memory.close()


class _PlantClock:
    """The plant's process's loop (see the module docstring)."""

    def __init__(self, plant: Plant, block: np.ndarray, config):
        self._plant, self._block = plant, block
        self._drives = [
            EmulatedDrive(j, config, rate_loop_in_plant=plant.rate_loop) for j in JOINTS
        ]
        self._clock = SlotClock(
            plant.period_s / config.realtime_rate,
            max_late_s=MAX_CATCH_UP_S,
            lead=_LEAD,
            gain=_GAIN,
            max_shift=_MAX_SHIFT,
        )
        self._steps = 0
        self._failure: str | None = None
        self._x = self._publish()

    def _publish(self) -> np.ndarray:
        x = self._plant.state()
        torques = [d.torque_Nm for d in self._drives]
        state = [self._plant.time_s, self._steps, self._failure is not None, *x, *torques]
        _publish(self._block, np.array(state))
        return x

    def run(self) -> str | None:
        """Steps until the host asks it to end (or is gone) or the plant
        fails; returns the failure."""
        block, clock = self._block, self._clock
        host = os.getppid()  # a host killed outright leaves no plant behind
        counts = np.zeros(len(JOINTS))  # each drive's torque commands at the last step
        last = _read(block, tries=1_000)[1:].reshape(len(JOINTS), _PER_DRIVE)
        while not block[_END] and self._failure is None and os.getppid() == host:
            now = time.monotonic()
            if not block[_RELEASED]:
                time.sleep(_NAP_S)
                continue
            clock.follow(now, block[_RELEASED])
            if now < clock.opening:
                time.sleep(clock.opening - now)
                continue
            read = _read(block)
            if read is None:  # the host is writing them: they come next
                commands, commanded = last, False
            else:
                commanded_at, commands = read[0], read[1:].reshape(len(JOINTS), _PER_DRIVE)
                last, commanded = commands, bool(np.all(commands[:, -1] > counts))
            wake = clock.due(now, commanded)
            if wake is not None:
                time.sleep(min(_NAP_S, wake - now))
                continue
            counts = commands[:, -1]
            self._step(commands)
            # Commanded, the clock keeps the host's commands a lead after its slots' opening.
            clock.step(commanded_at if commanded else None)
        return self._failure

    def _step(self, commands: np.ndarray) -> None:
        """One period under the drives' commands, then the new state published."""
        for drive, (applied, kp, kd, p, v, t, zero, _) in zip(self._drives, commands):
            drive.motor_mode = bool(applied)
            drive.command = MitCommand(p, v, kp, kd, t)
            drive.zero_rad = zero
        try:
            self._plant.advance(joint_torques(self._drives, self._x))
            self._steps += 1
        except RuntimeError as e:  # the contact solver failed to converge
            self._failure = str(e).strip().splitlines()[0]
        self._x = self._publish()
