"""A CAN bus whose robot end is in the host's process: drives that answer at once.

`interface: saurian_inline`, `channel: NAME`. The emulator opens the robot's
end of the bus NAME (`node="robot"`) in the host's process and gives it the
function that answers a frame (`answer`); the host's end, opened by the
transport, hands each frame it sends to that function in the sending thread,
and what the robot sends (replies, boom frames, error frames) waits in the
host's end until read. A reply is there when the host's send returns, as
from drives that answer in their own hardware, without waking another thread
or CPU: on a virtual machine a halted CPU may wake milliseconds late, which
no real drive does (see `hardware.scheduling`). Like `virtual`, it models no
bus timing, arbitration or errors (the emulator injects those). The host's
end is selectable: its file descriptor (a pipe) is readable while a frame
waits.
"""

import collections
import os
import select
import threading
import time

import can

from saurian_drake.systems.hardware import loopback

INTERFACE = "saurian_inline"
_NODES = ("host", "robot")
# The open ends, by node and channel.
_ENDS: dict[str, dict[str, "InlineBus"]] = {node: {} for node in _NODES}
_ENDS_LOCK = threading.Lock()


def register() -> None:
    """Makes `can.Bus(interface="saurian_inline", ...)` this module's bus."""
    loopback.register_interface(INTERFACE, __name__, "InlineBus")


class InlineBus(can.BusABC):
    """One end of an inline bus (see the module docstring)."""

    def __init__(self, channel, node: str = "host", **kwargs):
        if node not in _NODES:
            raise ValueError(f"node must be one of {_NODES}, got {node!r}")
        self._channel, self._node = str(channel), node
        self._peer_node = _NODES[1 - _NODES.index(node)]
        # The robot's end: called with each frame the host sends.
        self.answer = None
        self._frames: collections.deque = collections.deque()
        with _ENDS_LOCK:
            if self._channel in _ENDS[node]:
                raise can.CanInitializationError(
                    f"{INTERFACE} {self._channel}: its {node} end is open already"
                )
            _ENDS[node][self._channel] = self
        self._readable, self._signal = os.pipe()
        os.set_blocking(self._readable, False)
        self.channel_info = f"{INTERFACE} {node} {self._channel}"
        super().__init__(channel=channel, **kwargs)

    def send(self, msg: can.Message, timeout=None) -> None:
        peer = _ENDS[self._peer_node].get(self._channel)
        if peer is None:
            return  # nobody at the other end yet: the frame is lost
        if self._node == "robot":
            peer._deliver(msg)
        elif peer.answer is not None:
            peer.answer(msg)

    def _deliver(self, msg: can.Message) -> None:
        msg.timestamp = time.time()
        self._frames.append(msg)
        os.write(self._signal, b"\0")

    def _recv_internal(self, timeout):
        if not self._frames and timeout != 0:
            select.select([self._readable], [], [], timeout)
        try:
            os.read(self._readable, 1)
        except BlockingIOError:
            return None, False
        return self._frames.popleft(), False

    def fileno(self) -> int:
        return self._readable

    def shutdown(self) -> None:
        super().shutdown()
        with _ENDS_LOCK:
            if _ENDS[self._node].get(self._channel) is self:
                del _ENDS[self._node][self._channel]
        os.close(self._readable)
        os.close(self._signal)
