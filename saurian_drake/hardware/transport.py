"""The host's end of the robot's CAN buses: python-can I/O and the safe stop.

`CanTransport` owns one python-can Bus per configured bus, each read by a
Notifier thread into one queue. Per tick it sends every drive its command,
then collects the replies until each drive has answered or a wall-clock
deadline passes (no request-response round trips, never `send_periodic`).
It is a context manager: leaving it, however that happens, sends every
drive zero torque and "exit motor mode" (the safe stop, idempotent) and
closes the buses. Every frame sent or received is written to the capture
(python-can's Logger: candump .log or Vector .blf).

Frames are bytes here; their meaning is `hardware.protocol`'s, their checks
the interface's.
"""

import dataclasses
import logging
import queue
import threading
import time
from pathlib import Path

import can

from saurian_drake.hardware.config import JOINTS, CanHardware, bus_of, drive_of
from saurian_drake.hardware.protocol import (
    CAN_ERR_BUSOFF,
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    JointScale,
)

log = logging.getLogger(__name__)

# How long the safe stop waits for the drives to confirm (s, wall clock).
_STOP_CONFIRM_S = 0.05
# A failed send is retried once after this pause (s): the transmit buffer
# may have been full.
_SEND_RETRY_PAUSE_S = 2e-4
# Reader threads poll their bus with this timeout (s); closing waits for it.
_READER_POLL_S = 0.05


class CanFault(Exception):
    """A bus or drive fault that ends the run in the safe stop."""


@dataclasses.dataclass
class Received:
    """What arrived on the buses during one exchange."""

    # (bus index, frame) of every frame sent to the host, in arrival order.
    replies: list = dataclasses.field(default_factory=list)
    # The newest boom frame, if one came.
    boom: can.Message | None = None
    # Bus errors (error frames, reader exceptions), each a reason.
    errors: list = dataclasses.field(default_factory=list)


class BusCapture:
    """Every frame of a run, written with python-can's Logger (thread safe)."""

    def __init__(self, path: Path):
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._writer = can.Logger(str(path))
        self._lock = threading.Lock()

    def write(self, msg: can.Message) -> None:
        with self._lock:
            self._writer.on_message_received(msg)

    def stop(self) -> None:
        with self._lock:
            self._writer.stop()


def sent_copy(msg: can.Message, channel) -> can.Message:
    """The capture's record of a frame this end sent."""
    return can.Message(
        timestamp=time.time(),
        arbitration_id=msg.arbitration_id,
        is_extended_id=msg.is_extended_id,
        is_error_frame=msg.is_error_frame,
        data=msg.data,
        is_rx=False,
        channel=channel,
    )


def describe_error_frame(msg: can.Message) -> str:
    if msg.arbitration_id & CAN_ERR_BUSOFF:
        return "bus-off"
    return f"error frame (class 0x{msg.arbitration_id:X}, data {msg.data.hex(' ')})"


class _Inbox(can.Listener):
    """One bus's frames and reader errors into the transport's queue."""

    def __init__(self, index: int, sink: queue.SimpleQueue, capture: BusCapture | None):
        self._index = index
        self._sink = sink
        self._capture = capture

    def on_message_received(self, msg: can.Message) -> None:
        if self._capture is not None:
            self._capture.write(msg)
        self._sink.put((self._index, msg))

    def on_error(self, exc: Exception) -> None:
        self._sink.put((self._index, exc))


class CanTransport:
    """The host's end of the scenario's buses (a context manager)."""

    def __init__(self, config: CanHardware, *, capture_path: Path | None = None):
        self._config = config
        self._capture_path = capture_path
        self._names = [f"{b.interface}:{b.channel}" for b in config.buses]
        # joint -> (bus index, drive id), in the station's actuation order.
        self.address = {j: (bus_of(config, j), drive_of(config, j).drive_id) for j in JOINTS}
        self._scales = {j: JointScale(drive_of(config, j)) for j in JOINTS}
        self._buses: list[can.BusABC] = []
        self._notifiers: list[can.Notifier] = []
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._capture: BusCapture | None = None
        self._stopped = False
        # The reason of the safe stop after a fault; None otherwise.
        self.fault: str | None = None

    # ---- lifecycle ------------------------------------------------------

    @property
    def is_open(self) -> bool:
        return bool(self._buses)

    @property
    def capture_path(self) -> Path | None:
        """Where the bus capture is written (None: no capture)."""
        return self._capture_path

    def open(self) -> None:
        """Opens every bus (no frame is sent)."""
        if self._buses:
            return
        try:
            for bus in self._config.buses:
                self._buses.append(
                    can.Bus(interface=bus.interface, channel=bus.channel, bitrate=bus.bitrate)
                )
        except (can.CanError, OSError, ValueError, ImportError) as e:
            name = self._names[len(self._buses)]
            self._shutdown()
            raise CanFault(f"bus {len(self._buses)} ({name}) cannot be opened: {e}") from e
        if self._capture_path is not None:
            self._capture = BusCapture(self._capture_path)
        self._notifiers = [
            can.Notifier(bus, [_Inbox(i, self._queue, self._capture)], timeout=_READER_POLL_S)
            for i, bus in enumerate(self._buses)
        ]
        self._stopped = False
        self.fault = None
        log.info("opened %s", ", ".join(self._names))

    def close(self) -> None:
        """The safe stop (if not done yet), then closes the buses and capture."""
        if not self._buses:
            return
        self.safe_stop()
        self._shutdown()

    def _shutdown(self) -> None:
        for notifier in self._notifiers:
            notifier.stop(timeout=2 * _READER_POLL_S)
        for bus in self._buses:
            bus.shutdown()
        if self._capture is not None:
            self._capture.stop()
            log.info("bus capture in %s", self._capture.path)
        self._notifiers, self._buses, self._capture = [], [], None

    def __enter__(self) -> "CanTransport":
        self.open()
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        if exc_type is not None and not self._stopped:
            self.safe_stop(f"{exc_type.__name__}: {exc}" if str(exc) else exc_type.__name__)
        self.close()

    # ---- frames ---------------------------------------------------------

    def _send(self, bus_index: int, arbitration_id: int, data: bytes) -> None:
        """Sends one frame; raises CanFault if the bus refuses it twice."""
        msg = can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
        bus = self._buses[bus_index]
        try:
            try:
                bus.send(msg, timeout=self._config.watchdog.reply_deadline_s)
            except can.CanOperationError:
                time.sleep(_SEND_RETRY_PAUSE_S)
                bus.send(msg, timeout=self._config.watchdog.reply_deadline_s)
        except can.CanError as e:
            raise CanFault(f"bus {bus_index} ({self._names[bus_index]}): send failed: {e}") from e
        if self._capture is not None:
            self._capture.write(sent_copy(msg, self._config.buses[bus_index].channel))

    def _sort(self, item, received: Received, pending: set | None) -> None:
        """Files one queue item into `received`; drops it from `pending`."""
        index, msg = item
        if isinstance(msg, Exception):
            received.errors.append(f"bus {index} ({self._names[index]}): {msg}")
        elif msg.is_error_frame:
            received.errors.append(
                f"bus {index} ({self._names[index]}): {describe_error_frame(msg)}"
            )
        elif msg.arbitration_id == self._config.host_id and not msg.is_extended_id:
            if pending is None:
                log.debug("late reply on bus %d dropped: %s", index, msg.data.hex(" "))
                return
            received.replies.append((index, msg))
            if msg.data:
                pending.discard((index, msg.data[0]))
        elif index == self._config.boom.bus and msg.arbitration_id == self._config.boom.frame_id:
            received.boom = msg

    def _collect(self, received: Received, pending: set, deadline: float, done) -> None:
        """Sorts arrivals until `done()` or the deadline (monotonic), then drains."""
        while not done():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            try:
                item = self._queue.get(timeout=remaining)
            except queue.Empty:
                break
            self._sort(item, received, pending)
        self._drain(received, pending)

    def _drain(self, received: Received, pending: set | None) -> None:
        """Sorts what has already arrived, without waiting."""
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return
            self._sort(item, received, pending)

    def _require_active(self) -> None:
        if not self._buses:
            raise CanFault("the buses are not open")
        if self._stopped:
            raise CanFault(f"the drives are stopped ({self.fault or 'run ended'})")

    def start(self) -> Received:
        """Enters motor mode on every drive and waits for each, and for the boom.

        Raises CanFault naming what did not answer within the startup timeout.
        """
        if not self._buses:
            raise CanFault("the buses are not open")
        self._stopped = False
        self.fault = None
        received = Received()
        self._drain(received, None)
        for joint, (bus, drive_id) in self.address.items():
            self._send(bus, drive_id, ENTER_MOTOR_MODE)
        timeout = self._config.watchdog.startup_timeout_s
        deadline = time.monotonic() + timeout
        pending = set(self.address.values())
        self._collect(received, pending, deadline, lambda: not pending)
        if received.errors:
            raise CanFault(received.errors[0])
        missing = [j for j, a in self.address.items() if a in pending]
        if missing:
            raise CanFault(
                ", ".join(
                    f"drive {j} (id {self.address[j][1]}, bus {self.address[j][0]}"
                    f" {self._names[self.address[j][0]]})"
                    for j in missing
                )
                + f" did not answer 'enter motor mode' within {timeout:g} s"
            )
        self._collect(received, pending, deadline, lambda: received.boom is not None)
        if received.boom is None:
            boom = self._config.boom
            raise CanFault(
                f"boom node (id 0x{boom.frame_id:03X}, bus {boom.bus}) sent no frame "
                f"within {timeout:g} s"
            )
        log.info("every drive in motor mode")
        return received

    def exchange(self, commands: dict) -> Received:
        """Sends each joint's 8-byte command, then collects the replies.

        Replies still queued from earlier ticks are dropped first (they are
        stale); boom frames and errors are kept. A failed send is an error of
        the result.
        """
        self._require_active()
        received = Received()
        self._drain(received, None)
        try:
            for joint, data in commands.items():
                bus, drive_id = self.address[joint]
                self._send(bus, drive_id, data)
        except CanFault as e:
            received.errors.append(str(e))
            return received
        deadline = time.monotonic() + self._config.watchdog.reply_deadline_s
        pending = {self.address[j] for j in commands}
        self._collect(received, pending, deadline, lambda: not pending)
        return received

    def safe_stop(self, reason: str | None = None) -> None:
        """Zero torque, then "exit motor mode", to every drive (once).

        `reason` is the fault that caused it (None for a normal end). Send
        failures are logged and do not stop the others from being sent; a
        Ctrl-C meanwhile is raised once every frame is out.
        """
        if self._stopped or not self._buses:
            return
        self._stopped = True
        self.fault = reason
        if reason:
            log.error("safe stop: %s", reason)
        else:
            log.info("stop: zero torque and exit motor mode to every drive")
        frames = [(j, self._scales[j].torque_command(0.0)) for j in JOINTS]
        frames += [(j, EXIT_MOTOR_MODE) for j in JOINTS]
        interrupted = None
        for joint, data in frames:
            bus, drive_id = self.address[joint]
            while True:
                try:
                    self._send(bus, drive_id, data)
                except CanFault as e:
                    log.error("safe stop of drive %s: %s", joint, e)
                except KeyboardInterrupt as e:  # send it again (twice is harmless)
                    interrupted = e
                    continue
                break
        if interrupted is not None:
            raise interrupted
        received = Received()
        pending = set(self.address.values())
        self._collect(received, pending, time.monotonic() + _STOP_CONFIRM_S, lambda: not pending)
        if pending:
            log.warning(
                "no answer to 'exit motor mode' from %s",
                ", ".join(j for j, a in self.address.items() if a in pending),
            )
