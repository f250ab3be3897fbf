"""The hardware branch of the Saurian station, and the scope of a run on it.

`MakeCanHardwareStation(scenario)` is what `MakeSaurianStation(scenario)`
returns for `station: !CanHardware {...}`: a Diagram around the CanHardwareInterface with the
ports of the simulated station that controllers use.

.. pydrake_system::

    name: SaurianCanStation
    input_ports:
    - actuation      (4: [h_l, h_r, k_l, k_r], N·m)
    output_ports:
    - measured_state (14: [hip_x, hip_z, q_T, h_l, h_r, k_l, k_r] in m and
                      rad, then their rates)

Run it inside `hardware_session()`: the stations built there open their buses
at once, write their bus capture into the session's folder, and are
safe-stopped (zero torque, exit motor mode) and closed when the session
ends, however it ends (normal end, fault, exception, Ctrl-C, SIGTERM,
SIGHUP). Within the session SIGINT, SIGTERM and SIGHUP raise
`hardware.signals.Interrupted`, and every log record is written by a thread
of its own (never in the control loop: a blocked stderr cannot hold it up).
The interface freezes Python's heap when the loop starts (a full
collection of the ~200,000 objects of Drake, numpy and the diagram takes
about 65 ms: many periods, and beyond a reply deadline even in lockstep)
and, in real time, puts the loop's thread where `hardware.scheduling` says
(`hardware.scheduling`: SCHED_FIFO, CPUs); the session's end undoes both.
A session given a `hardware.snapshot.LiveSnapshot` hands it to its
stations: each tick then obeys its stop flag and writes its record there
(the live view, `saurian_drake.experiments.live_view`).
"""

import contextlib
import contextvars
import gc
import logging
import logging.handlers
import queue
import threading
from pathlib import Path

from pydrake.geometry import Meshcat
from pydrake.systems.framework import DiagramBuilder

from saurian_drake.systems.hardware.config import check_hardware
from saurian_drake.systems.hardware.interface import CanHardwareInterface
from saurian_drake.systems.hardware.signals import raise_on_signals
from saurian_drake.systems.hardware.transport import CanTransport
from saurian_drake.systems.terrain import make_profile

log = logging.getLogger(__name__)

# Closing a session waits this long for its log records to be written (s).
_LOG_FLUSH_S = 1.0

_SESSION = contextvars.ContextVar("saurian_hardware_session", default=None)


class HardwareSession:
    """The transports of the CAN stations built during one run."""

    def __init__(self, stack: contextlib.ExitStack, capture_dir: Path | None, snapshot=None):
        self._stack = stack
        self.capture_dir = capture_dir
        # Where the stations' ticks go for a live view (None: no view).
        self.snapshot = snapshot
        self.transports: list[CanTransport] = []
        self.interfaces: list[CanHardwareInterface] = []

    def adopt(self, transport: CanTransport) -> None:
        """Opens the transport now; the session's end closes it."""
        self._stack.enter_context(transport)
        self.transports.append(transport)

    @property
    def fault(self) -> str | None:
        """The first stop's fault, or drives it could not confirm, if any."""
        return next((t.outcome for t in self.transports if t.outcome), None)


class _LogPump:
    """Writes queued log records to the handlers they were meant for."""

    def __init__(self, handlers: list):
        self.records: queue.SimpleQueue = queue.SimpleQueue()
        self._handlers = handlers or [logging.lastResort]
        self._thread = threading.Thread(target=self._pump, name="saurian-log", daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        while (record := self.records.get()) is not None:
            for handler in self._handlers:
                if record.levelno >= handler.level:
                    handler.handle(record)

    def stop(self) -> None:
        self.records.put(None)
        self._thread.join(timeout=_LOG_FLUSH_S)


@contextlib.contextmanager
def queued_logging():
    """Within: the root logger's records are queued, and written by a thread."""
    root = logging.getLogger()
    handlers = root.handlers[:]
    pump = _LogPump(handlers)
    root.handlers = [logging.handlers.QueueHandler(pump.records)]
    try:
        yield
    finally:
        root.handlers = handlers
        pump.stop()


@contextlib.contextmanager
def hardware_session(capture_dir: Path | None = None, snapshot=None):
    """The scope of a run on hardware (see the module docstring); yields it.

    With a `snapshot` (a `hardware.snapshot.LiveSnapshot`) the stations
    built in the session write their ticks there and obey its stop flag.
    """
    with contextlib.ExitStack() as stack:
        stack.callback(gc.unfreeze)
        stack.enter_context(raise_on_signals())
        stack.enter_context(queued_logging())
        session = HardwareSession(stack, capture_dir, snapshot)
        # After the buses' stop and close (an exit stack unwinds backwards).
        stack.callback(lambda: [i.release_loop() for i in session.interfaces])
        token = _SESSION.set(session)
        try:
            yield session
        finally:
            _SESSION.reset(token)


def stop_robot(station, fall_reason: str | None = None) -> None:
    """The safe stop of a CAN station's robot now: a walk's end, or its fall."""
    interface = station.GetSubsystemByName("can_hardware_interface")
    interface.stop(f"fall: {fall_reason}" if fall_reason else None)


def MakeCanHardwareStation(scenario, meshcat: Meshcat | None = None):
    """The station over CAN for `scenario.hardware` (meshcat is not used)."""
    config = scenario.hardware
    check_hardware(config, period_s=scenario.controller.period_s)
    session = _SESSION.get()
    capture = None
    if session is not None and session.capture_dir is not None and config.capture_file:
        capture = Path(session.capture_dir) / config.capture_file
    transport = CanTransport(config, capture_path=capture)
    if session is not None:
        session.adopt(transport)
    builder = DiagramBuilder()
    interface = builder.AddNamedSystem(
        "can_hardware_interface",
        CanHardwareInterface(
            config,
            transport,
            period_s=scenario.controller.period_s,
            drive_damping_Nms_per_rad=scenario.controller.drive_damping_Nms_per_rad,
            # Checked every tick: a fall stops the drives within the tick.
            fall_limits=scenario.fall,
            terrain_segments=make_profile(scenario.terrain).segments,
            snapshot=session.snapshot if session is not None else None,
        ),
    )
    if session is not None:
        session.interfaces.append(interface)
    builder.ExportInput(interface.GetInputPort("actuation"), "actuation")
    builder.ExportOutput(interface.GetOutputPort("measured_state"), "measured_state")
    station = builder.Build()
    station.set_name("saurian_can_station")
    return station
