"""A CAN bus between two processes of this machine, over UDP on 127.0.0.1 only.

python-can's `virtual` interface joins buses inside one process; for the
emulator in a process of its own (so that its Python does not share the
host's interpreter lock), this interface joins two: `interface:
saurian_loopback`, `channel: "PORT"` is the bus whose host end listens on
127.0.0.1:PORT and whose robot end (`node="robot"`, the emulator) listens on
PORT + 1, each sending its frames to the other. Nothing leaves the loopback
address, and there is no multicast. It models no timing, arbitration or
errors (the emulator injects those), like `virtual`.

A datagram is one frame: timestamp (double), arbitration id (uint32),
flags (extended, remote, error), length, then the data bytes.
"""

import random
import socket
import struct
import time

import can
import can.util

INTERFACE = "saurian_loopback"
_HOST = "127.0.0.1"
_HEADER = struct.Struct("!dIBB")
_EXTENDED, _REMOTE, _ERROR = 1, 2, 4
_NODES = ("host", "robot")


def free_udp_ports(count: int) -> int:
    """The first of `count` consecutive free UDP ports of 127.0.0.1."""
    while True:
        first = random.randrange(20000, 60000)
        sockets = []
        try:
            for port in range(first, first + count):
                sockets.append(socket.socket(socket.AF_INET, socket.SOCK_DGRAM))
                sockets[-1].bind(("127.0.0.1", port))
            return first
        except OSError:
            continue
        finally:
            for s in sockets:
                s.close()


def register_interface(name: str, module: str, class_name: str) -> None:
    """Makes `can.Bus(interface=name, ...)` the bus class `module.class_name`.

    python-can finds interfaces in its table of backends (filled from its own
    list and the "can.interface" entry points) and checks names against its
    set of valid ones: both learn this one here, so that it works without
    reinstalling the package.
    """
    can.interfaces.BACKENDS.setdefault(name, (module, class_name))
    valid = frozenset({*can.util.VALID_INTERFACES, name})
    can.interfaces.VALID_INTERFACES = can.util.VALID_INTERFACES = can.VALID_INTERFACES = valid


def register() -> None:
    """Makes `can.Bus(interface="saurian_loopback", ...)` this module's bus."""
    register_interface(INTERFACE, __name__, "LoopbackBus")


def encode(msg: can.Message, stamp: float) -> bytes:
    """The datagram of a frame sent at `stamp` (time.time())."""
    flags = (
        (_EXTENDED if msg.is_extended_id else 0)
        | (_REMOTE if msg.is_remote_frame else 0)
        | (_ERROR if msg.is_error_frame else 0)
    )
    data = bytes(msg.data)
    return _HEADER.pack(stamp, msg.arbitration_id, flags, len(data)) + data


def decode(datagram: bytes, channel) -> can.Message:
    stamp, arbitration_id, flags, length = _HEADER.unpack_from(datagram)
    return can.Message(
        timestamp=stamp,
        arbitration_id=arbitration_id,
        is_extended_id=bool(flags & _EXTENDED),
        is_remote_frame=bool(flags & _REMOTE),
        is_error_frame=bool(flags & _ERROR),
        data=datagram[_HEADER.size : _HEADER.size + length],
        channel=channel,
    )


class LoopbackBus(can.BusABC):
    """One end of a loopback bus (see the module docstring)."""

    def __init__(self, channel, node: str = "host", **kwargs):
        if node not in _NODES:
            raise ValueError(f"node must be one of {_NODES}, got {node!r}")
        port = int(channel)
        mine, peer = (port, port + 1) if node == "host" else (port + 1, port)
        self.channel_info = f"{INTERFACE} {node} 127.0.0.1:{mine} -> {peer}"
        self._channel = channel
        self._peer = (_HOST, peer)
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.bind((_HOST, mine))
        except OSError as e:
            self._socket.close()
            raise can.CanInitializationError(f"127.0.0.1:{mine}: {e}") from e
        super().__init__(channel=channel, **kwargs)

    def _recv_internal(self, timeout):
        self._socket.settimeout(timeout)
        try:
            datagram = self._socket.recv(256)
        except (TimeoutError, BlockingIOError):
            return None, False
        except OSError as e:
            raise can.CanOperationError(f"receive failed: {e}") from e
        return decode(datagram, self._channel), False

    def send(self, msg: can.Message, timeout=None) -> None:
        try:
            self._socket.sendto(encode(msg, time.time()), self._peer)
        except ConnectionRefusedError:
            return  # nobody listens at the other end yet: the frame is lost
        except OSError as e:
            raise can.CanOperationError(f"send failed: {e}") from e

    def fileno(self) -> int:
        return self._socket.fileno()

    def shutdown(self) -> None:
        super().shutdown()
        self._socket.close()
