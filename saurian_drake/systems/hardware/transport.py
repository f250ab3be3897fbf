"""The host's end of the robot's CAN buses: python-can I/O and the safe stop.

`CanTransport` owns one python-can Bus per configured bus. Buses with a file
descriptor (socketcan, the loopback buses) are read by the control loop's
own thread, waiting on all of them at once with select (no thread switch
between a reply and the loop); others (virtual, pcan, ...) each by a Notifier
thread into one queue. Only interfaces whose `recv(timeout=0)` is a poll
(socketcan and this project's loopback and inline buses) are read in the
loop's thread; every other (serial, slcan, pcan, virtual, ...) gets a reader
thread even when it has a file descriptor, since a `recv` there may block
for the port's own timeout whatever it is asked (python-can's `serial`
does). Every read is bounded: a drain takes at most `MAX_DRAIN_FRAMES`
frames and ends at its deadline, so that a node streaming without pause
cannot hold up the loop, the start or the stop. Every frame is stamped with
its arrival (`time.monotonic`, when read). Per tick it sends every drive its command, then collects
the replies until each drive has answered, or a bus error (an error frame,
bus-off, a reader exception) or a frame of an unknown id has come (either
ends the wait at once), or the tick's deadline passes. No request-response
round trips, never `send_periodic`.

Replies carry no sequence number; the transport pairs each drive's replies
with its frames in order, one each (an answer to a frame unanswered for
longer than `watchdog.reply_timeout_s` counts as lost), and a drive whose
replies come after their tick's deadline more than `watchdog.max_late_replies`
times in a row, or that answers more than `watchdog.max_double_replies`
commands in a row more than once, is a fault of that drive.

It is a context manager: leaving it, however that happens, is the safe stop
(see `safe_stop`; idempotent; nothing to stop before the first "enter motor
mode" went out) and closes the buses. The bus capture
(`hardware.capture`: candump .log or Vector .blf) is written by a process
of its own, best effort: it never blocks nor breaks a tick or the stop.

Frames are bytes here; their meaning is `hardware.protocol`'s, their checks
the interface's.
"""

import collections
import dataclasses
import logging
import queue
import select
import time
from pathlib import Path

import can

from saurian_drake.systems.hardware import inline, loopback
from saurian_drake.systems.hardware.capture import BusCapture
from saurian_drake.systems.hardware.config import JOINTS, CanHardware, bus_of, drive_of
from saurian_drake.systems.hardware.protocol import (
    CAN_ERR_BUSOFF,
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    JointScale,
)
from saurian_drake.systems.hardware.signals import deferred_signals, raised_signal

log = logging.getLogger(__name__)

loopback.register()
inline.register()

# A refused send is tried again after this pause (s), until its deadline.
_SEND_RETRY_PAUSE_S = 1e-4
# Reader threads poll their bus with this timeout (s); closing waits for it.
_READER_POLL_S = 0.05
# An exit frame waits at most this long for the answer to the zero torque
# sent before it (s), so that a later reply answers the exit frame.
_ZERO_REPLY_WAIT_S = 1e-3
# Closing waits this long for the capture's writer (s).
_CAPTURE_CLOSE_S = 1.0
# Interfaces whose recv(timeout=0) returns at once (read in the loop's thread).
POLLING_INTERFACES = frozenset({"socketcan", loopback.INTERFACE, inline.INTERFACE})
# A drain reads at most this many frames (then the rest waits for the next look).
MAX_DRAIN_FRAMES = 256
# One look at a readable bus reads at most this many frames from it.
_READ_BATCH = 16
# A drive's frames awaiting their answers, at most (older ones count as lost).
_MAX_UNANSWERED = 64


class CanFault(Exception):
    """A bus or drive fault that ends the run in the safe stop."""


class BusUnavailable(CanFault):
    """A bus that cannot be opened: nothing was sent (the message names the
    scenario's field)."""


@dataclasses.dataclass
class Received:
    """What arrived on the buses during one exchange."""

    # (bus index, arrival, frame) of every reply of a configured drive, in
    # arrival order (arrival: time.monotonic() in the reader thread).
    replies: list = dataclasses.field(default_factory=list)
    # The newest boom frame, if one came, and its arrival.
    boom: can.Message | None = None
    boom_arrival: float = 0.0
    # Faults seen on the buses (error frames, bus-off, reader exceptions,
    # frames of unknown ids, failed sends), each a reason.
    errors: list = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class StopRecord:
    """How the safe stop went."""

    # The fault that caused it (None: a normal end).
    reason: str | None
    # Wall-clock times (time.time()): the stop began; the last "exit motor
    # mode" frame went out (None: none did).
    began_at: float
    last_exit_at: float | None
    # Drives whose exit frame never went out, and those that did not answer
    # after it within the stop deadline.
    not_sent: list
    not_confirmed: list

    @property
    def unconfirmed(self) -> list:
        return [j for j in JOINTS if j in self.not_sent or j in self.not_confirmed]


def _fileno(bus: can.BusABC) -> int:
    """The bus's file descriptor, -1 if it has none."""
    try:
        return bus.fileno()
    except (NotImplementedError, can.CanError, OSError):
        return -1


class _DriveBook:
    """One drive's frames awaiting answers and its runs of late and double answers."""

    __slots__ = ("deadlines", "answers", "late_run", "late_by_s", "double_run")

    def __init__(self):
        # The deadline (monotonic) of each frame sent and not answered yet, oldest first.
        self.deadlines: collections.deque = collections.deque(maxlen=_MAX_UNANSWERED)
        # Replies since the last command; replies in a row after their deadline
        # and how late the last was (s); commands in a row answered more than once.
        self.answers = 0
        self.late_run = 0
        self.late_by_s = 0.0
        self.double_run = 0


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
        self._sink.put((self._index, time.monotonic(), msg))
        if self._capture is not None:
            self._capture.record(self._index, msg)

    def on_error(self, exc: Exception) -> None:
        self._sink.put((self._index, time.monotonic(), exc))


class CanTransport:
    """The host's end of the scenario's buses (a context manager)."""

    def __init__(self, config: CanHardware, *, capture_path: Path | None = None):
        self._config = config
        self._capture_path = capture_path
        self._names = [f"{b.interface}:{b.channel}" for b in config.buses]
        # joint -> (bus index, drive id), in the station's actuation order.
        self.address = {j: (bus_of(config, j), drive_of(config, j).drive_id) for j in JOINTS}
        self._drives = set(self.address.values())
        self._joint_at = {a: j for j, a in self.address.items()}
        self._zero_torque = {j: JointScale(drive_of(config, j)).torque_command(0.0) for j in JOINTS}
        self._buses: list[can.BusABC] = []
        self._notifiers: list[can.Notifier] = []
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        # Selectable buses: file descriptor -> bus index, and what was read
        # but not handed out yet. None: the buses have reader threads.
        self._readers: dict[int, int] | None = None
        self._inbox: collections.deque = collections.deque()
        self._capture: BusCapture | None = None
        self._stopped = False
        # Whether an "enter motor mode" went out since the last stop (else
        # nothing needs stopping).
        self._entered = False
        self._books = {a: _DriveBook() for a in self._drives}
        watchdog = config.watchdog
        self._lost_after_s = watchdog.reply_timeout_s
        self._max_late = watchdog.max_late_replies
        self._max_double = watchdog.max_double_replies
        # How the last safe stop went (None before one).
        self.stop_record: StopRecord | None = None

    # ---- lifecycle ------------------------------------------------------

    @property
    def is_open(self) -> bool:
        return bool(self._buses)

    @property
    def capture_path(self) -> Path | None:
        """Where the bus capture is written (None: no capture)."""
        return self._capture_path

    @property
    def fault(self) -> str | None:
        """The fault that caused the safe stop, if any."""
        return self.stop_record.reason if self.stop_record else None

    @property
    def outcome(self) -> str | None:
        """The fault, and the drives the stop could not confirm; None if all went well."""
        record = self.stop_record
        if record is None:
            return None
        parts = [record.reason] if record.reason else []
        stop_ms = f"{self._config.watchdog.stop_deadline_s * 1e3:g} ms"
        if record.unconfirmed:
            why = []
            if record.not_sent:
                why.append(f"exit frame not sent to {', '.join(record.not_sent)}")
            if record.not_confirmed:
                why.append(f"no answer after it from {', '.join(record.not_confirmed)}")
            parts.append(
                f"still in motor mode: {', '.join(record.unconfirmed)} "
                f"({'; '.join(why)} within {stop_ms})"
            )
        return "; ".join(parts) or None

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
            i = len(self._buses)
            self._shutdown()
            raise BusUnavailable(
                f"field 'station.buses[{i}]': {self._names[i]} cannot be opened: {e}"
            ) from e
        if self._capture_path is not None:
            self._capture = BusCapture(self._capture_path, [b.channel for b in self._config.buses])
        descriptors = [
            _fileno(bus) if b.interface in POLLING_INTERFACES else -1
            for b, bus in zip(self._config.buses, self._buses)
        ]
        if all(fd >= 0 for fd in descriptors):
            self._readers = {fd: i for i, fd in enumerate(descriptors)}
        else:
            self._readers = None
            self._notifiers = [
                can.Notifier(bus, [_Inbox(i, self._queue, self._capture)], timeout=_READER_POLL_S)
                for i, bus in enumerate(self._buses)
            ]
        self._stopped = False
        self._entered = False
        self.stop_record = None
        log.info("opened %s", ", ".join(self._names))

    def close(self) -> None:
        """The safe stop (if not done yet), then closes the buses and capture."""
        with deferred_signals():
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
        self._readers = None
        self._inbox.clear()

    def __enter__(self) -> "CanTransport":
        self.open()
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        with deferred_signals() as signals:
            if exc_type is not None and not self._stopped:
                self.safe_stop(_reason_of(exc))
            self.close()
            if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
                signals.drop()  # an interrupt is already unwinding

    # ---- frames ---------------------------------------------------------

    def _transmit(self, bus_index: int, arbitration_id: int, data: bytes, timeout: float) -> None:
        """Sends one frame (raises what python-can raises), then records it."""
        msg = can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
        self._buses[bus_index].send(msg, timeout=timeout)
        if self._capture is not None:
            self._capture.record_sent(bus_index, arbitration_id, data)

    def _send_by(self, bus_index: int, arbitration_id: int, data: bytes, deadline: float) -> None:
        """Sends one frame, retrying until the deadline (monotonic); else CanFault."""
        while True:
            try:
                self._transmit(
                    bus_index, arbitration_id, data, max(deadline - time.monotonic(), 0.0)
                )
                return
            except (can.CanError, OSError) as e:
                if time.monotonic() + _SEND_RETRY_PAUSE_S >= deadline:
                    raise CanFault(
                        f"bus {bus_index} ({self._names[bus_index]}): send failed: {e}"
                    ) from e
                time.sleep(_SEND_RETRY_PAUSE_S)

    def _sort(self, item, received: Received, pending: set | None) -> None:
        """Files one queue item into `received`; drops it from `pending`.

        With `pending` None (a drain at a tick's start) replies are stale and
        dropped, but unknown ids and errors still count.
        """
        index, arrival, msg = item
        where = f"bus {index} ({self._names[index]})"
        if isinstance(msg, Exception):
            received.errors.append(f"{where}: {msg}")
        elif msg.is_error_frame:
            received.errors.append(f"{where}: {describe_error_frame(msg)}")
        elif msg.arbitration_id == self._config.host_id and not msg.is_extended_id:
            drive = (index, msg.data[0]) if msg.data else None
            if drive is not None and drive not in self._drives:
                received.errors.append(f"reply from unknown drive id {msg.data[0]} on bus {index}")
                return
            if drive is not None:
                self._book_reply(drive, arrival, received)
            if pending is not None:
                received.replies.append((index, arrival, msg))
                pending.discard(drive)
        elif (
            index == self._config.boom.bus
            and msg.arbitration_id == self._config.boom.frame_id
            and not msg.is_extended_id
        ):
            received.boom, received.boom_arrival = msg, arrival
        else:
            received.errors.append(f"{where}: frame from unknown id 0x{msg.arbitration_id:03X}")

    def _book_reply(self, drive, arrival: float, received: Received) -> None:
        """Pairs a drive's reply with its oldest frame awaiting one; a fault
        of `received` if the drive has answered late, or twice, too often."""
        book = self._books[drive]
        book.answers += 1
        if book.answers == 2:  # a second answer to one command
            book.double_run += 1
            if book.double_run > self._max_double:
                received.errors.append(
                    f"{self._drive_name(drive)}: answers twice, {book.double_run} commands "
                    f"in a row answered more than once (at most {self._max_double})"
                )
        deadlines = book.deadlines
        while deadlines and arrival - deadlines[0] > self._lost_after_s:
            deadlines.popleft()  # never answered: lost
        if not deadlines:
            return  # it answers no frame of this host's
        late_by = arrival - deadlines.popleft()
        if late_by <= 0.0:
            book.late_run = 0
            return
        book.late_run += 1
        book.late_by_s = late_by
        if book.late_run > self._max_late:
            received.errors.append(
                f"{self._drive_name(drive)}: answers late, {book.late_run} replies in a row "
                f"after their tick's {self._config.watchdog.reply_deadline_s * 1e3:g} ms "
                f"reply deadline (at most {self._max_late}; the last {late_by * 1e3:.1f} ms "
                "after it)"
            )

    def _drive_name(self, drive) -> str:
        bus, drive_id = drive
        return f"drive {self._joint_at[drive]} (id {drive_id}, bus {bus})"

    def _sent(self, drive, deadline: float) -> None:
        """Books a frame sent to a drive, to be answered by `deadline` (monotonic)."""
        book = self._books[drive]
        if book.answers < 2:
            book.double_run = 0
        book.answers = 0
        book.deadlines.append(deadline)

    def _next(self, timeout: float):
        """The next arrival, (bus index, arrival, frame or reader exception), waiting
        at most `timeout` (s); None if none came (possibly sooner)."""
        if self._readers is None:
            try:
                return self._queue.get(timeout=timeout) if timeout > 0 else self._queue.get_nowait()
            except queue.Empty:
                return None
        if not self._inbox:
            ready, _, _ = select.select(list(self._readers), [], [], max(timeout, 0.0))
            for fd in ready:
                index = self._readers[fd]
                bus = self._buses[index]
                try:
                    for _ in range(_READ_BATCH):
                        msg = bus.recv(timeout=0.0)
                        if msg is None:
                            break
                        self._inbox.append((index, time.monotonic(), msg))
                        if self._capture is not None:
                            self._capture.record(index, msg)
                except (can.CanError, OSError) as e:
                    self._inbox.append((index, time.monotonic(), e))
        return self._inbox.popleft() if self._inbox else None

    def _collect(self, received: Received, pending: set, deadline: float, done) -> None:
        """Sorts arrivals until `done()`, an error or the deadline, then drains."""
        while not done() and not received.errors:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            item = self._next(remaining)
            if item is not None:
                self._sort(item, received, pending)
        self._drain(received, pending, deadline)

    def _drain(self, received: Received, pending: set | None, until: float) -> None:
        """Sorts what has already arrived, without waiting: at most
        `MAX_DRAIN_FRAMES` frames, and after `until` (monotonic) no more than
        a tick is owed (a reply of each drive and a boom frame)."""
        owed = len(self._drives)
        for i in range(MAX_DRAIN_FRAMES):
            item = self._next(0.0)
            if item is None:
                return
            self._sort(item, received, pending)
            if i >= owed and time.monotonic() >= until:
                return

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
        self.stop_record = None
        received = Received()
        timeout = self._config.watchdog.startup_timeout_s
        deadline = time.monotonic() + timeout
        self._drain(received, None, deadline)
        self._books = {a: _DriveBook() for a in self._drives}
        for bus, drive_id in self.address.values():
            self._entered = True  # from now on the drives may be in motor mode
            self._sent((bus, drive_id), deadline)
            self._send_by(bus, drive_id, ENTER_MOTOR_MODE, deadline)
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
        if received.errors:
            raise CanFault(received.errors[0])
        if received.boom is None:
            boom = self._config.boom
            raise CanFault(
                f"boom node (id 0x{boom.frame_id:03X}, bus {boom.bus}) sent no frame "
                f"within {timeout:g} s"
            )
        log.info("every drive in motor mode")
        return received

    def exchange(self, commands: dict, deadline: float | None = None) -> Received:
        """Sends each joint's 8-byte command, then collects the replies.

        `deadline` (monotonic) bounds the sends and the wait; by default
        `watchdog.reply_deadline_s` from now. Replies still queued from
        earlier ticks are dropped first (they are stale); boom frames and
        errors are kept. A send refused until the deadline is an error of
        the result (the remaining commands are not sent).
        """
        self._require_active()
        if deadline is None:
            deadline = time.monotonic() + self._config.watchdog.reply_deadline_s
        received = Received()
        self._drain(received, None, deadline)
        try:
            for joint, data in commands.items():
                address = self.address[joint]
                self._sent(address, deadline)
                self._send_by(address[0], address[1], data, deadline)
        except CanFault as e:
            received.errors.append(str(e))
            return received
        pending = {self.address[j] for j in commands}
        self._collect(received, pending, deadline, lambda: not pending)
        return received

    def safe_stop(self, reason: str | None = None) -> None:
        """Zero torque, then "exit motor mode", to every drive (once).

        `reason` is the fault that caused it (None for a normal end). Frames
        first: each is retried (a full transmit buffer, a failed send) until
        `watchdog.stop_deadline_s` after the stop began, the drives taken in
        turn so that one bus's trouble does not hold up the other's. A
        drive's exit frame waits for its answer to the zero torque (at most
        1 ms), so that only a reply arriving after the exit frame, until the
        same deadline, confirms it. Drives unconfirmed are named in
        `outcome`. Nothing is logged before every frame is out, and SIGINT,
        SIGTERM and SIGHUP wait until the stop is done (`hardware.signals`).
        Before the first "enter motor mode" went out no drive is in motor
        mode: nothing is sent, and the stop ends at once.
        """
        with deferred_signals():
            if self._stopped or not self._buses:
                return
            if not self._entered:
                self._stopped = True
                self.stop_record = StopRecord(reason, time.time(), None, [], [])
                log.info("stop before any drive entered motor mode: nothing to send (%s)", reason)
                return
            began_at = time.time()
            deadline = time.monotonic() + self._config.watchdog.stop_deadline_s
            queued = {j: [self._zero_torque[j], EXIT_MOTOR_MODE] for j in JOINTS}
            book = _StopBook()
            last_exit_at = None
            failures: dict[str, str] = {}
            while queued:
                self._file_stop_replies(book, wait_s=0.0)
                progress = False
                for joint in list(queued):
                    frames = queued[joint]
                    exit_frame = len(frames) == 1
                    if exit_frame and not book.may_exit(joint):
                        continue
                    bus, drive_id = self.address[joint]
                    if exit_frame:  # what came before the exit frame answers something else
                        self._file_stop_replies(book, wait_s=0.0)
                    before = time.monotonic()
                    try:
                        self._transmit(bus, drive_id, frames[0], timeout=0.0)
                    except (can.CanError, OSError) as e:
                        failures[joint] = str(e)
                        continue
                    frames.pop(0)
                    progress = True
                    if exit_frame:
                        book.exit_sent[joint] = before
                        last_exit_at = time.time()
                        del queued[joint]
                    else:
                        book.zero_sent[joint] = before
                if not queued or time.monotonic() >= deadline:
                    break
                if not progress:
                    time.sleep(_SEND_RETRY_PAUSE_S)
            while len(book.confirmed) < len(book.exit_sent):
                remaining = deadline - time.monotonic()
                self._file_stop_replies(book, wait_s=remaining)
                if remaining <= 0:
                    break
            self._stopped = True
            self.stop_record = record = StopRecord(
                reason=reason,
                began_at=began_at,
                last_exit_at=last_exit_at,
                not_sent=[j for j in JOINTS if j in queued],
                not_confirmed=[j for j in book.exit_sent if j not in book.confirmed],
            )
            # Every frame is out: now the log.
            if reason:
                log.error("safe stop: %s", reason)
            else:
                log.info("stop: zero torque and exit motor mode to every drive")
            for joint in record.not_sent:
                log.error("safe stop of drive %s: %s", joint, failures.get(joint))
            if record.unconfirmed:
                log.error("%s", self.outcome)

    def _file_stop_replies(self, book: "_StopBook", *, wait_s: float) -> None:
        """Files the replies arrived (waiting up to wait_s for one) into the
        stop's book: at most `MAX_DRAIN_FRAMES`."""
        item = self._next(wait_s)
        for _ in range(MAX_DRAIN_FRAMES):
            if item is None:
                return
            index, arrival, msg = item
            if (
                isinstance(msg, can.Message)
                and not msg.is_error_frame
                and msg.arbitration_id == self._config.host_id
                and msg.data
            ):
                joint = self._joint_at.get((index, msg.data[0]))
                if joint is not None:
                    book.file(joint, arrival)
            item = self._next(0.0)


class _StopBook:
    """When the stop's frames went out to each joint, and which answered after them."""

    def __init__(self):
        self.zero_sent: dict[str, float] = {}
        self.exit_sent: dict[str, float] = {}
        self.zero_answered: set[str] = set()
        self.confirmed: set[str] = set()

    def file(self, joint: str, arrival: float) -> None:
        if joint in self.exit_sent:
            if arrival >= self.exit_sent[joint]:
                self.confirmed.add(joint)
        elif joint in self.zero_sent and arrival >= self.zero_sent[joint]:
            self.zero_answered.add(joint)

    def may_exit(self, joint: str) -> bool:
        """Whether the joint's exit frame may go: its zero torque answered, or 1 ms passed."""
        return joint in self.zero_answered or (
            time.monotonic() >= self.zero_sent[joint] + _ZERO_REPLY_WAIT_S
        )


def _reason_of(exc: BaseException) -> str:
    """The stop reason of an exception leaving the transport.

    A signal raised in the session is the reason whatever it surfaced as (a
    GeneratorExit, pybind's TypeError: it can land inside any call).
    """
    signalled = raised_signal()
    if signalled is not None:
        return signalled.reason
    describe = getattr(exc, "reason", None)
    if isinstance(describe, str):
        return describe
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted (SIGINT)"
    name = type(exc).__name__
    return f"{name}: {exc}" if str(exc) else name
