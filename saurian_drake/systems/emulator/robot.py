"""A wire-level emulator of the robot: four drives and the boom node on CAN.

`CanRobotEmulator(scenario)` sits on the far end of the scenario's buses and
answers as the protocol says, backed by the simulated station (the Drake
contact plant). It has two clocks, chosen by `hardware.realtime_rate`:

- free running (rate r > 0), like the real robot: a thread of its own steps
  the plant one control period at each slot of its own wall-clock schedule
  (t0 + k·period/r, 1 kHz at the shipped period), under the torques the
  drives hold (their latest commands), and the boom node broadcasts after
  each step at its own period; each drive answers each frame at once with
  its state after the latest step, from another thread, even while a step
  takes long (a touchdown's contact solve took 7 ms once). The plant holds still (the robot is
  held) until every drive has had a torque command in motor mode.
- lockstep (r = 0), for tests and slow machines: once a command has come for
  every drive, the plant advances one control period, then the boom node
  broadcasts the new pose and each drive answers with its new state. A run
  is then deterministic and as fast as the CPU allows; the host-emulator
  loop has the delay of the simulated station (the measurement a command is
  computed from is one period old when it is applied).

Special frames are answered at once with the current state; while the plant
waits the boom node repeats its frame at its period (free running) or every
20 ms of wall time (lockstep). `EmulatorProcess` runs it in a process of its
own, for buses between processes (`hardware.loopback`).

On inline buses (`hardware.inline`) it has no thread: each frame the host
sends is answered in the host's thread before its send returns, and what
the robot does between frames (due bus errors, delayed replies, the boom
node's frames on its own wall-clock schedule) is done as the next frame
comes. Free running, the plant then steps in a process of its own
(`plant.PlantProcess`, behind shared memory), so that neither the
replies nor the host's loop wait for another CPU; in lockstep the host's
fourth command of a period steps it in the host's thread.

A drive applies the MIT law t = kp (p - p_m) + kd (v - v_m) + t_ff
(`model.drives.mit_torque`, motor side, clamped to its torque range) in
motor mode, nothing otherwise. The faults of
`scenario.hardware.emulator.faults` start at their emulated time; after a
bus-off, nothing the emulator sends on that bus gets through (what the host
sends still arrives, as after the host's bus-off recovery). For measuring
the stop, the emulator keeps the wall-clock time (time.time()) each fault
first acted (`fault_started_at`; a drifting position: when it left the
joint's limits) and each drive's last "exit motor mode" (`exit_received_at`).
"""

import functools
import gc
import heapq
import logging
import math
import select
import signal
import threading
import time
from pathlib import Path

import can
import numpy as np

from saurian_drake.errors import ScenarioError
from saurian_drake.systems.emulator.clock import SlotClock
from saurian_drake.systems.emulator.plant import (
    MAX_CATCH_UP_S,
    EmulatedDrive,
    Plant,
    PlantProcess,
    Serving,
    joint_torques,
)
from saurian_drake.systems.hardware import inline, loopback, scheduling
from saurian_drake.systems.hardware.capture import BusCapture
from saurian_drake.systems.hardware.config import (
    JOINTS,
    BusOff,
    CorruptBytes,
    DelayReplies,
    DoubleReplies,
    DropReplies,
    ErrorFrame,
    FreezeBoom,
    PositionOutOfRange,
    StopBoom,
    StopDrive,
    WrongId,
    check_hardware,
)
from saurian_drake.systems.hardware.protocol import (
    CAN_ERR_BUSOFF,
    CAN_ERR_CRTL,
    COMMAND_LENGTH,
    BoomPose,
    MitCommand,
    MitReply,
    decode_command,
    encode_boom,
    encode_reply,
    special_frame,
)

log = logging.getLogger(__name__)

loopback.register()
inline.register()

# Boom frames repeat this often (s, wall clock) while the lockstep plant waits.
_IDLE_BROADCAST_S = 0.02
# The emulator's thread wakes at least this often (s): a reply may be due.
_MAX_NAP_S = 0.005


def _has_fileno(bus: can.BusABC) -> bool:
    try:
        return bus.fileno() >= 0
    except NotImplementedError:
        return False


class _BusListener(can.Listener):
    def __init__(self, emulator: "CanRobotEmulator", index: int):
        self._emulator = emulator
        self._index = index

    def on_message_received(self, msg: can.Message) -> None:
        self._emulator._on_frame(self._index, msg)

    def on_error(self, exc: Exception) -> None:
        log.error("emulator, bus %d: %s", self._index, exc)


class CanRobotEmulator:
    """The robot's far end of the CAN buses (a context manager; see module)."""

    def __init__(self, scenario, *, initial_state=None, capture_path: Path | None = None):
        self._config = config = scenario.hardware
        self._period = scenario.controller.period_s
        check_hardware(config, period_s=self._period)
        self.free_running = config.realtime_rate > 0
        self._slot = self._period / config.realtime_rate if self.free_running else 0.0
        self._boom_every = max(1, round(config.boom.period_s / self._period))
        # While the plant waits, the boom node repeats its frame this often
        # (s, wall clock): at its own period when free running.
        self._idle_broadcast_s = config.boom.period_s if self.free_running else _IDLE_BROADCAST_S
        # On inline buses the host's sends are answered in its thread; free
        # running, the plant then steps in a process of its own.
        self._inline = all(b.interface == inline.INTERFACE for b in config.buses)
        remote = self._inline and self.free_running
        self._remote = PlantProcess(scenario, initial_state=initial_state) if remote else None
        self._plant = None if remote else Plant(scenario, initial_state)
        # The boom node's period of the wall clock, and its next frame's time.
        self._boom_period_s = config.boom.period_s / config.realtime_rate if remote else 0.0
        self._next_broadcast = 0.0
        # When `_poll` last looked, and how often it looks at most (s).
        self._polled_at = -math.inf
        self._poll_every_s = 0.1 * self._slot
        # The plant models the drives' own rate loop (see EmulatedDrive).
        loop = scenario.controller.drive_damping_Nms_per_rad > 0
        self._drives = {j: EmulatedDrive(j, config, rate_loop_in_plant=loop) for j in JOINTS}
        self._by_address = {(d.bus, d.drive_id): d for d in self._drives.values()}
        self._faults = list(config.emulator.faults)
        self._rng = np.random.default_rng(config.emulator.seed)
        self._capture_path = capture_path
        self._lock = threading.RLock()
        self._pending: set[str] = set()
        self._delayed: list = []  # heap of (due, sequence, bus, frame)
        self._sequence = 0
        self._bus_off: set[int] = set()
        self._last_broadcast = 0.0
        self._last_boom: bytes | None = None
        self._released = False
        self._buses: list[can.BusABC] = []
        self._selectable = False
        self._notifiers: list[can.Notifier] = []
        self._capture: BusCapture | None = None
        self._stopping = threading.Event()
        # Set when every drive has had its command: the plant may step.
        self._commanded = threading.Event()
        self._thread: threading.Thread | None = None
        self._stepper: threading.Thread | None = None
        # Why the free-running plant stopped, if it failed.
        self.plant_failure: str | None = None
        # For tests and summaries: the last frame each drive received, the
        # plant steps taken, frames received and sent, and the stop's times
        # (see the module docstring).
        self.last_received: dict[str, bytes] = {}
        self.steps = 0
        self.frames_in = 0
        self.frames_out = 0
        self.fault_started_at: dict[int, float] = {}
        self.exit_received_at: dict[str, float] = {}
        # The plant after the latest step: its time, measured state and each
        # drive's reply (the frames' threads read only these, never Drake).
        self._time = 0.0
        self._x = np.zeros(14)
        self._replies: dict[str, bytes] = {}
        if self._plant is not None:
            self._stepped()

    # ---- lifecycle ------------------------------------------------------

    def __enter__(self) -> "CanRobotEmulator":
        if self._remote is not None:
            self._remote.__enter__()
            time_s, _, _, x, _ = self._remote.read()
            self._stepped(time_s, x)
        for i, bus in enumerate(self._config.buses):
            # On a loopback or inline bus the emulator is the robot's end.
            ends = (loopback.INTERFACE, inline.INTERFACE)
            end = {"node": "robot"} if bus.interface in ends else {}
            try:
                self._buses.append(
                    can.Bus(
                        interface=bus.interface, channel=bus.channel, bitrate=bus.bitrate, **end
                    )
                )
            except (can.CanError, OSError, ValueError, ImportError) as e:
                self.__exit__(None, None, None)
                raise ScenarioError(
                    f"field 'station.buses[{i}]': {bus.interface}:{bus.channel} cannot be "
                    f"opened: {e}"
                ) from None
            if self._inline:
                self._buses[-1].answer = functools.partial(self._on_inline_frame, i)
        if self._capture_path is not None:
            self._capture = BusCapture(self._capture_path, [b.channel for b in self._config.buses])
        # Buses with a file descriptor (loopback, socketcan) are read by the
        # clock's own thread, waiting on all of them at once: no thread
        # switch between a frame and its answer. Others get a reader thread;
        # inline buses need neither.
        self._selectable = all(_has_fileno(bus) for bus in self._buses) and not self._inline
        if not self._selectable and not self._inline:
            self._notifiers = [
                can.Notifier(bus, [_BusListener(self, i)], timeout=0.05)
                for i, bus in enumerate(self._buses)
            ]
        if not self._inline:
            self._thread = threading.Thread(target=self._run, name="saurian-emulator", daemon=True)
            self._thread.start()
        if self.free_running and not self._inline:
            self._stepper = threading.Thread(
                target=self._step, name="saurian-emulator-plant", daemon=True
            )
            self._stepper.start()
        log.info(
            "emulating drives %s and the boom node on %s, %s",
            ", ".join(JOINTS),
            ", ".join(f"{b.interface}:{b.channel}" for b in self._config.buses),
            (f"free running at {1 / self._slot:g} Hz" if self.free_running else "in lockstep")
            + (", answering in the host's thread" if self._inline else ""),
        )
        return self

    def __exit__(self, *exc) -> None:
        self._stopping.set()
        self._commanded.set()
        for thread in (self._thread, self._stepper):
            if thread is not None:
                thread.join(timeout=1.0)
        if self._selectable:  # what was sent before the end still arrived
            self._wait(time.monotonic())
        for notifier in self._notifiers:
            notifier.stop(timeout=0.2)
        for bus in self._buses:
            bus.shutdown()
        if self._capture is not None:
            self._capture.stop()
        self._notifiers, self._buses = [], []
        if self._remote is not None:
            self._remote.__exit__(*exc)
            self.plant_failure = self._remote.plant_failure

    @property
    def time_s(self) -> float:
        """Emulated time (s)."""
        return self._time

    @property
    def fault_time(self) -> float | None:
        """When the first fault acted (time.time()), if one did."""
        return min(self.fault_started_at.values(), default=None)

    # ---- the wire -------------------------------------------------------

    def _send(self, bus: int, msg: can.Message) -> None:
        if bus in self._bus_off:
            return
        self._buses[bus].send(msg)
        self.frames_out += 1
        if self._capture is not None:
            self._capture.record_sent(bus, msg.arbitration_id, bytes(msg.data))

    def _on_frame(self, bus: int, msg: can.Message) -> None:
        with self._lock:
            self.frames_in += 1
            if self._capture is not None:
                self._capture.record(bus, msg)
            drive = self._by_address.get((bus, msg.arbitration_id))
            if drive is None or msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
                return
            data = bytes(msg.data)
            self.last_received[drive.joint] = data
            special = special_frame(data)
            if special is not None:
                self._special(drive, special)
                self._answer([drive])
            elif len(data) == COMMAND_LENGTH:
                drive.command = decode_command(data, drive.scale.drive.ranges)
                self._pending.add(drive.joint)
                if self.free_running:
                    drive.commanded = drive.commanded or drive.motor_mode
                    self._released = self._released or all(
                        d.commanded for d in self._drives.values()
                    )
                    self._answer([drive])
                    if len(self._pending) == len(self._drives):
                        self._commanded.set()
                    return
                if len(self._pending) == len(self._drives):
                    self._pending.clear()
                    self._period_passes()
                    self._answer(self._drives.values())

    def _on_inline_frame(self, bus: int, msg: can.Message) -> None:
        """A frame the host sends on an inline bus, in the host's thread."""
        with self._lock:
            self._poll()
            self._on_frame(bus, msg)
            drive = self._by_address.get((bus, msg.arbitration_id))
            if self._remote is not None and drive is not None:
                self._remote.command(
                    drive,
                    applied=not self._active(StopDrive, drive, mark=False),
                    torque_command=len(msg.data) == COMMAND_LENGTH
                    and special_frame(bytes(msg.data)) is None,
                )
                if self._released:
                    self._remote.release()

    def _poll(self) -> None:
        """On inline buses, what the robot did since the host's last frame:
        the plant's new steps (and the bus errors due), delayed replies now
        due, and the boom node's frame when due. With the plant in its own
        process, the boom node keeps its own schedule of the wall clock
        (a frame per period, checked at each frame of the host), as the
        real one does, whether or not the plant stepped: a plant that
        failed, though, stops it. Frames that come within a tenth of a
        period of the last look (a tick's other commands) find it as it
        was."""
        now = time.monotonic()
        if now - self._polled_at < self._poll_every_s:
            return
        self._polled_at = now
        if self._remote is not None:
            time_s, steps, failed, x, torques = self._remote.read()
            if steps != self.steps:
                for drive in self._drives.values():
                    drive.torque_Nm = torques[drive.index]
                self.steps = steps
                self._stepped(time_s, x)
                self._bus_errors()
            if not failed and now >= self._next_broadcast:
                self._broadcast()
                period = self._boom_period_s
                # Half a period of slack: the host's frames come with jitter.
                self._next_broadcast = max(self._next_broadcast + period, now + period / 2)
        elif now - self._last_broadcast >= self._idle_broadcast_s:
            self._broadcast()
        while self._delayed and self._delayed[0][0] <= now:
            _, _, bus, msg = heapq.heappop(self._delayed)
            self._send(bus, msg)

    def _special(self, drive: EmulatedDrive, what: str) -> None:
        if what == "enter":
            drive.motor_mode = True
        elif what == "exit":
            drive.motor_mode = False
            drive.command = MitCommand()
            self.exit_received_at[drive.joint] = time.time()
        else:  # "zero"
            p, _ = self._motor_state(drive)
            drive.zero_rad += p
            self._replies[drive.joint] = self._reply_data(drive)

    def _motor_state(self, drive: EmulatedDrive):
        return drive.motor_state(self._x)

    def _period_passes(self) -> None:
        """One control period in lockstep (the lock held throughout)."""
        self._advance(self._torques())
        self._after_step()

    def _torques(self) -> np.ndarray:
        """The joint torques the drives apply over the next step (under the lock)."""
        drives = self._drives.values()
        stopped = {d for d in drives if self._active(StopDrive, d)}
        return joint_torques(drives, self._x, stopped=stopped)

    def _advance(self, torques: np.ndarray) -> None:
        """One control period of the plant (free running: without the lock)."""
        self._plant.advance(torques)

    def _after_step(self) -> None:
        """The new state for the replies, due bus errors, the boom's frame (under the lock)."""
        self._stepped()
        self.steps += 1
        self._bus_errors()
        if self.steps % self._boom_every == 0:
            self._broadcast()

    def _stepped(self, time_s: float | None = None, x=None) -> None:
        """The plant's new state (the local plant's by default) and the replies from it."""
        if x is None:
            time_s, x = self._plant.time_s, self._plant.state()
        self._time, self._x = time_s, x
        self._replies = {j: self._reply_data(d) for j, d in self._drives.items()}

    def _reply_data(self, drive: EmulatedDrive, position_offset_rad: float = 0.0) -> bytes:
        p, v = self._motor_state(drive)
        p += position_offset_rad
        reply = MitReply(drive.drive_id, p, v, drive.torque_Nm)
        return encode_reply(reply, drive.scale.drive.ranges)

    def _mark(self, index: int) -> None:
        self.fault_started_at.setdefault(index, time.time())

    def _bus_errors(self) -> None:
        """The error frames of the ErrorFrame and BusOff faults that are due."""
        for i, fault in enumerate(self._faults):
            if (
                isinstance(fault, (ErrorFrame, BusOff))
                and i not in self.fault_started_at
                and self.time_s >= fault.start_s
            ):
                busoff = isinstance(fault, BusOff)
                self._send(
                    fault.bus,
                    can.Message(
                        is_error_frame=True,
                        arbitration_id=CAN_ERR_BUSOFF if busoff else CAN_ERR_CRTL,
                        data=bytes(8),
                    ),
                )
                self._mark(i)
                if busoff:
                    self._bus_off.add(fault.bus)

    def _broadcast(self) -> None:
        self._last_broadcast = time.monotonic()
        x = self._x
        data = encode_boom(BoomPose(x[0], x[1], x[2]))
        for i, fault in enumerate(self._faults):
            if isinstance(fault, (StopBoom, FreezeBoom)) and self.time_s >= fault.start_s:
                self._mark(i)
                if isinstance(fault, StopBoom):
                    return
                data = self._last_boom or data
        self._last_boom = data
        self._send(
            self._config.boom.bus,
            can.Message(arbitration_id=self._config.boom.frame_id, data=data, is_extended_id=False),
        )

    def _active(self, kind, drive: EmulatedDrive, *, mark: bool = True):
        """The first started fault of this kind on the drive, or None."""
        for i, fault in enumerate(self._faults):
            if (
                isinstance(fault, kind)
                and fault.joint in ("", drive.joint)
                and self.time_s >= fault.start_s
            ):
                if mark:
                    self._mark(i)
                return fault
        return None

    def _answer(self, drives) -> None:
        """Each drive's reply with its current state, faults applied."""
        for drive in drives:
            if self._active(StopDrive, drive):
                continue
            drop = self._active(DropReplies, drive)
            if drop and self._rng.random() < drop.share:
                continue
            data = self._replies[drive.joint]
            drift = self._active(PositionOutOfRange, drive, mark=False)
            if drift:
                offset = drift.drift_rad_per_s * (self.time_s - drift.start_s)
                lo, hi = drive.scale.drive.limits_rad
                if not lo <= self._x[3 + drive.index] + offset <= hi:
                    self._mark(self._faults.index(drift))
                motor = drive.scale.motor_position(offset) - drive.scale.motor_position(0.0)
                data = self._reply_data(drive, motor)
            data = bytearray(data)
            corrupt = self._active(CorruptBytes, drive)
            if corrupt and self._rng.random() < corrupt.share:
                first = corrupt.first_byte
                data[first:] = self._rng.integers(
                    0, 256, len(data) - first, dtype=np.uint8
                ).tobytes()
            wrong = self._active(WrongId, drive)
            if wrong:
                data[0] = wrong.answer_id & 0xFF
            msg = can.Message(
                arbitration_id=self._config.host_id, data=bytes(data), is_extended_id=False
            )
            delay = self._active(DelayReplies, drive)
            for _ in range(2 if self._active(DoubleReplies, drive) else 1):
                if delay:
                    self._sequence += 1
                    heapq.heappush(
                        self._delayed,
                        (time.monotonic() + delay.delay_s, self._sequence, drive.bus, msg),
                    )
                else:
                    self._send(drive.bus, msg)

    def _run(self) -> None:
        """The frames' clock: delayed replies and, while the plant waits, the
        boom node's idle frames; frames on selectable buses are answered here."""
        self._place(0)
        while not self._stopping.is_set():
            with self._lock:
                now = time.monotonic()
                while self._delayed and self._delayed[0][0] <= now:
                    _, _, bus, msg = heapq.heappop(self._delayed)
                    self._send(bus, msg)
                if self.free_running and self._released:
                    wake = now + _MAX_NAP_S  # the plant's steps broadcast
                else:
                    if now - self._last_broadcast >= self._idle_broadcast_s:
                        self._broadcast()
                    wake = min(self._last_broadcast + self._idle_broadcast_s, now + _MAX_NAP_S)
                if self._delayed:
                    wake = min(wake, self._delayed[0][0])
            self._wait(wake)

    def _step(self) -> None:
        """The free-running plant's clock, a thread of its own (Drake's step
        releases the interpreter lock, and the drives answer meanwhile: a
        touchdown's step can take several periods of the contact solver).

        The k-th step falls in the k-th period of its own clock
        [t0 + k·T, t0 + (k + 1)·T) (`clock.SlotClock`, t0 the release): as
        soon as every drive has had a command since the step before (right
        after the drives answered), at mid-period otherwise. A plant that
        fails (the contact solver gives up) stops, and so does the boom
        node: the host's watchdog sees it.
        """
        self._place(1)
        clock = SlotClock(self._slot, max_late_s=MAX_CATCH_UP_S)
        while not self._stopping.is_set():
            torques = None
            with self._lock:
                now = time.monotonic()
                wake = now + _MAX_NAP_S
                if self._released:
                    clock.follow(now, now)  # its first slot opens as it sees the release
                    commanded = len(self._pending) == len(self._drives)
                    due = clock.due(now, commanded)
                    if due is None:
                        torques = self._torques()
                        self._pending.clear()
                        clock.step()
                    else:
                        wake = due
            if torques is None:
                self._commanded.wait(timeout=max(wake - time.monotonic(), 0.0))
                self._commanded.clear()
                continue
            try:
                self._advance(torques)
            except RuntimeError as e:  # the contact solver failed to converge
                self.plant_failure = str(e).strip().splitlines()[0]
                log.error("the emulated plant stopped at t = %.3f s: %s", self._time, e)
                return
            with self._lock:
                self._after_step()

    def _place(self, below: int) -> None:
        """This thread where `emulator.scheduling` says (free running), at its
        priority less `below`: the plant's steps yield to the frames."""
        wanted = self._config.emulator.scheduling
        if not self.free_running:
            return
        priority = max(wanted.fifo_priority - below, 0) if wanted.fifo_priority else 0
        for what in scheduling.place(priority, wanted.cpus)[1]:
            log.warning("hardware.emulator.scheduling: the OS refused %s", what)

    def _wait(self, wake: float) -> None:
        """Until `wake` (monotonic), answering what arrives on selectable buses."""
        pause = wake - time.monotonic()
        if not self._selectable:
            if pause > 0:
                self._stopping.wait(timeout=pause)
            return
        readers = {bus.fileno(): i for i, bus in enumerate(self._buses)}
        ready, _, _ = select.select(list(readers), [], [], max(pause, 0.0))
        for fd in ready:
            bus = self._buses[readers[fd]]
            while (msg := bus.recv(timeout=0.0)) is not None:
                self._on_frame(readers[fd], msg)


# What an emulator in a process of its own reports when it ends.
_SUMMARY = (
    "steps",
    "frames_in",
    "frames_out",
    "last_received",
    "fault_started_at",
    "exit_received_at",
    "time_s",
    "plant_failure",
)


def _serve(connection, scenario, initial_state, capture_path) -> None:
    """The emulator's process: runs it until told to stop, then reports."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the host ends it, after its stop
    try:
        emulator = CanRobotEmulator(
            scenario, initial_state=initial_state, capture_path=capture_path
        ).__enter__()
    except Exception as e:  # reported to the parent, which raises it
        connection.send(("error", f"{type(e).__name__}: {e}"))
        return
    # What exists now lives for the run: a full collection of it (tens of
    # ms) would silence every drive beyond the host's reply timeout.
    gc.freeze()
    connection.send(("ready", None))
    try:
        connection.recv()
    except EOFError:  # the parent is gone
        pass
    emulator.__exit__(None, None, None)
    connection.send(("summary", {name: getattr(emulator, name) for name in _SUMMARY}))


class EmulatorProcess:
    """`CanRobotEmulator` in a process of its own (a context manager).

    For loopback buses (`hardware.loopback`): the emulator's Python then does
    not share the host's interpreter lock. Its summary (`steps`, frames, the
    last frame each drive received, the stop's times) is this object's once
    it has ended.
    """

    def __init__(self, scenario, *, initial_state=None, capture_path: Path | None = None):
        self._arguments = (scenario, initial_state, capture_path)
        self._serving: Serving | None = None
        self.steps = self.frames_in = self.frames_out = 0
        self.time_s = 0.0
        self.plant_failure: str | None = None
        self.last_received: dict[str, bytes] = {}
        self.fault_started_at: dict[int, float] = {}
        self.exit_received_at: dict[str, float] = {}

    @property
    def fault_time(self) -> float | None:
        """When the first fault acted (time.time()), if one did."""
        return min(self.fault_started_at.values(), default=None)

    def __enter__(self) -> "EmulatorProcess":
        self._serving = Serving(
            _serve, self._arguments, name="saurian-emulator", what="the emulator's process"
        )
        return self

    def __exit__(self, *exc) -> None:
        try:
            self._serving.connection.send("stop")
        except BrokenPipeError:
            pass  # it ended early: its summary says so
        for name, value in self._serving.summary({}).items():
            setattr(self, name, value)
