"""The bus budget: how much of each configured bus the robot's frames take.

Classical CAN, standard 11-bit ids: a frame of n data bytes is 47 + 8n bit
times (start of frame to end of frame) and, with worst-case bit stuffing of
the 34 + 8n stuffed bits, floor((33 + 8n)/4) more: 111 to 135 for 8 bytes,
95 to 115 for 6. Each tick a drive takes one command (8 bytes) and one reply
(6); the boom node adds one 8-byte frame per broadcast on its bus.
"""

import dataclasses

from saurian_drake.systems.hardware.config import CanHardware
from saurian_drake.systems.hardware.protocol import BOOM_LENGTH, COMMAND_LENGTH, REPLY_LENGTH


def frame_bits(data_bytes: int) -> tuple[int, int]:
    """Bit times of a standard data frame: (nominal, worst-case stuffing)."""
    nominal = 47 + 8 * data_bytes
    return nominal, nominal + (33 + 8 * data_bytes) // 4


@dataclasses.dataclass
class BusLoad:
    """The load of one bus."""

    bus: int
    # "interface:channel".
    name: str
    bitrate: int
    drives: list
    boom: bool
    # Share of the bit rate, nominal and with worst-case bit stuffing.
    nominal: float
    worst_case: float
    # Frames per second on the bus.
    frames_per_s: float


def bus_loads(config: CanHardware, rate_hz: float) -> list[BusLoad]:
    """The load of every bus at the control rate (ticks per second)."""
    command, reply, boom = (frame_bits(n) for n in (COMMAND_LENGTH, REPLY_LENGTH, BOOM_LENGTH))
    loads = []
    for i, bus in enumerate(config.buses):
        n = len(bus.drives)
        has_boom = config.boom.bus == i
        boom_rate = 1.0 / config.boom.period_s if has_boom else 0.0
        bits = [n * rate_hz * (command[k] + reply[k]) + boom_rate * boom[k] for k in (0, 1)]
        loads.append(
            BusLoad(
                bus=i,
                name=f"{bus.interface}:{bus.channel}",
                bitrate=bus.bitrate,
                drives=list(bus.drives),
                boom=has_boom,
                nominal=bits[0] / bus.bitrate,
                worst_case=bits[1] / bus.bitrate,
                frames_per_s=2 * n * rate_hz + boom_rate,
            )
        )
    return loads


def overloaded(config: CanHardware, loads: list[BusLoad]) -> list[BusLoad]:
    """The buses whose worst-case load is above the configured ceiling."""
    return [load for load in loads if load.worst_case > config.max_bus_load]
