"""The transport on a serial-line interface whose recv ignores its timeout.

python-can's `serial` interface (the framing of serial-line adapters' firmware)
blocks in `recv` for the port's own timeout whatever it is asked; with a node
streaming boom frames at 1 kHz a read that polls until the bus is quiet
never ends. Here the bus is pyserial's `socket://` URL on a TCP server of
the test (127.0.0.1 only) that streams boom frames at 1 kHz and records what
the host sends; no drive answers.
"""

import signal
import socket
import struct
import threading
import time

import pytest

from saurian_drake.systems.hardware.config import CanBus, CanHardware
from saurian_drake.systems.hardware.protocol import ENTER_MOTOR_MODE, EXIT_MOTOR_MODE
from saurian_drake.systems.hardware.signals import Interrupted, raise_on_signals
from saurian_drake.systems.hardware.transport import CanFault, CanTransport

pytest.importorskip("serial")  # pyserial: the test extra has it

BOOM_ID = 0x0B0


def serial_frame(arbitration_id: int, data: bytes) -> bytes:
    """A frame as python-can's serial interface frames it (no timestamp)."""
    header = struct.pack("<BIBI", 0xAA, 0, len(data), arbitration_id)
    return header + data + b"\xbb"


class StreamingNode:
    """A TCP server on 127.0.0.1 that streams boom frames at 1 kHz to the one
    host that connects, and records (time.monotonic(), id, data) of every
    frame the host sends."""

    def __init__(self):
        self._server = socket.create_server(("127.0.0.1", 0))
        self.url = f"socket://127.0.0.1:{self._server.getsockname()[1]}"
        self.received: list = []
        self.boom_frames = 0
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._serve, daemon=True)]
        self._threads[0].start()

    def _serve(self) -> None:
        self._server.settimeout(5.0)
        try:
            connection, _ = self._server.accept()
        except OSError:
            return
        reader = threading.Thread(target=self._read, args=(connection,), daemon=True)
        reader.start()
        frame = serial_frame(BOOM_ID, bytes(8))
        start = time.monotonic()
        try:
            while not self._stop.is_set():
                connection.sendall(frame)
                self.boom_frames += 1
                time.sleep(max(start + self.boom_frames * 1e-3 - time.monotonic(), 0.0))
        except OSError:  # the host closed the port
            pass
        connection.close()

    def _read(self, connection) -> None:
        buffer = b""
        while True:
            try:
                chunk = connection.recv(4096)
            except OSError:
                return
            if not chunk:
                return
            now = time.monotonic()
            buffer += chunk
            while len(buffer) >= 11 and len(buffer) >= 11 + buffer[5]:
                length = buffer[5]
                (arbitration_id,) = struct.unpack("<I", buffer[6:10])
                self.received.append((now, arbitration_id, buffer[10 : 10 + length]))
                buffer = buffer[11 + length :]

    def frames(self, data: bytes) -> list:
        return [(t, i) for t, i, d in self.received if d == data]

    def close(self) -> None:
        self._stop.set()
        self._server.close()


@pytest.fixture
def node():
    node = StreamingNode()
    yield node
    node.close()


def serial_config(node, startup_timeout_s: float) -> CanHardware:
    config = CanHardware(buses=[CanBus(interface="serial", channel=node.url)], capture_file="")
    config.watchdog.startup_timeout_s = startup_timeout_s
    return config


def test_the_start_ends_within_its_timeout_on_a_streaming_serial_bus(node):
    timeout = 0.3
    with CanTransport(serial_config(node, timeout)) as transport:
        began = time.monotonic()
        with pytest.raises(CanFault, match=r"did not answer 'enter motor mode' within 0\.3 s"):
            transport.start()
        ended = time.monotonic()
    assert node.boom_frames > 100  # it streamed throughout
    # Bounded by the timeout: the loop never reads until the bus is quiet.
    assert timeout <= ended - began < timeout + 0.5
    # Every drive was asked to enter motor mode, then to exit it (the safe stop).
    assert sorted(i for _, i in node.frames(ENTER_MOTOR_MODE)) == [1, 2, 3, 4]
    assert sorted(i for _, i in node.frames(EXIT_MOTOR_MODE)) == [1, 2, 3, 4]


def test_a_signal_during_the_start_ends_it_in_the_safe_stop_within_100_ms(node):
    """The start would wait 10 s for drives that never answer; SIGTERM 0.2 s in."""
    main = threading.get_ident()
    sent_at = []

    def terminate():
        time.sleep(0.2)
        sent_at.append(time.monotonic())
        signal.pthread_kill(main, signal.SIGTERM)

    transport = CanTransport(serial_config(node, 10.0))
    with pytest.raises(Interrupted) as interrupted, raise_on_signals():
        with transport:
            threading.Thread(target=terminate, daemon=True).start()
            transport.start()
    ended = time.monotonic()
    assert interrupted.value.exit_code == 143
    assert transport.fault == "terminated by SIGTERM"
    exits = node.frames(EXIT_MOTOR_MODE)
    assert sorted(i for _, i in exits) == [1, 2, 3, 4]
    last_exit_ms = (max(t for t, _ in exits) - sent_at[0]) * 1e3
    print(f"\nSIGTERM in the start: last exit frame {last_exit_ms:.1f} ms after the signal")
    assert last_exit_ms <= 100
    # Closing the port is pyserial's: its socket:// handler sleeps 0.3 s there.
    assert ended - sent_at[0] < 1.0


def test_a_signal_before_motor_mode_sends_nothing_and_ends_at_once(node):
    transport = CanTransport(serial_config(node, 10.0))
    with pytest.raises(Interrupted) as interrupted, raise_on_signals():
        with transport:
            signal.raise_signal(signal.SIGINT)
    assert interrupted.value.exit_code == 130
    assert transport.fault == "interrupted (SIGINT)"
    assert transport.stop_record.last_exit_at is None
    time.sleep(0.05)  # anything sent would have arrived by now
    assert node.received == []
