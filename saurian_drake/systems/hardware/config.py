"""The scenario's description of the robot over CAN (`station: !CanHardware {...}`).

Plain dataclasses with a default for every field, loaded with
`yaml_load_typed` as part of the scenario; `CanHardware` is the CAN branch
of the scenario's station (`systems.scenario.Station`). Joint and motor sides are related
per drive by

    joint angle  = direction * motor position / gear_ratio + zero_offset_rad
    joint rate   = direction * motor velocity / gear_ratio
    joint torque = direction * gear_ratio * motor torque

so a drive with the defaults (direction +1, gear ratio 1, offset 0) reports
the joint itself. This module imports nothing from the scenario, station or
walk modules (the scenario imports it).
"""

import dataclasses
import os
import typing

import can
from pydrake.common.yaml import yaml_load_typed

from saurian_drake.errors import ScenarioError
from saurian_drake.model.robot import default_can_drive, load_robot
from saurian_drake.systems.fields import non_negative, positive
from saurian_drake.systems.hardware import inline, loopback

# The station's actuation order; drives are named by these.
JOINTS = ("h_l", "h_r", "k_l", "k_r")



@dataclasses.dataclass
class DriveRanges:
    """The value ranges of a drive's MIT-mode frames (motor side, per firmware)."""

    # Position range [lo, hi] of the 16-bit field (rad).
    position_rad: typing.List[float] = dataclasses.field(default_factory=lambda: [-12.5, 12.5])
    # Velocity range [lo, hi] of the 12-bit field (rad/s).
    velocity_rad_per_s: typing.List[float] = dataclasses.field(
        default_factory=lambda: [-25.64, 25.64]
    )
    # Stiffness range [lo, hi] of the 12-bit field (N·m/rad).
    kp_Nm_per_rad: typing.List[float] = non_negative(factory=lambda: [0.0, 500.0])
    # Damping range [lo, hi] of the 12-bit field (N·m·s/rad).
    kd_Nms_per_rad: typing.List[float] = non_negative(factory=lambda: [0.0, 5.0])
    # Torque range [lo, hi] of the 12-bit fields, command and reply (N·m).
    torque_Nm: typing.List[float] = dataclasses.field(default_factory=lambda: [-18.0, 18.0])


@dataclasses.dataclass
class Drive:
    """One joint's motor drive."""

    # The joint it moves: h_l, h_r, k_l or k_r.
    joint: str = "h_l"
    # Its CAN id (standard 11-bit; commands go to it, its replies to the host).
    drive_id: int = 1
    # The value ranges its firmware scales frames with.
    ranges: DriveRanges = dataclasses.field(default_factory=DriveRanges)
    # +1 or -1: the sign between motor and joint rotation.
    direction: int = 1
    # Motor turns per joint turn.
    gear_ratio: float = positive(1.0)
    # Joint angle at motor position zero (rad).
    zero_offset_rad: float = 0.0
    # Joint angles [lo, hi] beyond which the run stops (rad).
    limits_rad: typing.List[float] = dataclasses.field(
        default_factory=lambda: list(default_can_drive("limits_rad"))
    )
    # Largest joint torque ever sent (N·m); commands are clamped to it.
    max_torque_Nm: float = dataclasses.field(
        default_factory=lambda: float(default_can_drive("max_torque_Nm"))
    )
    # Largest plausible joint rate (rad/s); a reply reporting more is a fault.
    max_rate_rad_per_s: float = 20.0


@dataclasses.dataclass
class CanMap:
    """A robot's CAN map (its folder's file the robot file names)."""

    drives: typing.List[Drive] = dataclasses.field(default_factory=list)


def robot_drives(robot=None) -> typing.List[Drive]:
    """The drives of a robot's CAN map (the default robot unless named)."""
    r = load_robot(robot)
    if r.can_map_path is None:
        raise ScenarioError(f"{r.name} has no CAN map: {r.file.no_can_map_reason}")
    try:
        return yaml_load_typed(schema=CanMap, filename=str(r.can_map_path)).drives
    except (RuntimeError, ValueError) as e:
        raise ScenarioError(f"{r.can_map_path}: {e}") from None


def _default_drives() -> typing.List[Drive]:
    return robot_drives()


@dataclasses.dataclass
class CanBus:
    """One CAN bus, as python-can opens it, and the drives on it."""

    # python-can interface: socketcan, pcan, slcan, virtual, ...
    interface: str = "socketcan"
    # Its channel: can0, PCAN_USBBUS1, /dev/ttyACM0, any name for virtual.
    channel: str = "can0"
    # Bit rate (bit/s); socketcan takes it from `ip link` instead.
    bitrate: int = 1_000_000
    # The joints whose drives are on this bus.
    drives: typing.List[str] = dataclasses.field(default_factory=lambda: list(JOINTS))


@dataclasses.dataclass
class BoomNode:
    """The boom's sensor node: hip travel, hip height and torso pitch."""

    # Index (in `buses`) of the bus it broadcasts on.
    bus: int = 0
    # Its standard CAN id.
    frame_id: int = 0x0B0
    # How often it broadcasts (s); for the bus budget and the emulator.
    period_s: float = positive(1.0e-3)
    # Cutoff of the low-pass filter on its difference quotients, the rates (Hz).
    rate_cutoff_Hz: float = 60.0


@dataclasses.dataclass
class Watchdog:
    """What ends a run in the safe stop, and how long the host waits.

    Every time here is wall-clock time (`time.monotonic`).
    """

    # Replies are collected for at most this long after a tick's commands
    # are sent (s); a late reply counts as missed. In real time it must be
    # shorter than the control period.
    reply_deadline_s: float = 0.8e-3
    # A drive that has not answered for longer than this stops the run (s).
    reply_timeout_s: float = 5.0e-3
    # A boom frame older than this stops the run (s).
    boom_timeout_s: float = 10.0e-3
    # The boom node is frozen (a fault) when its frames stay bit-identical
    # for longer than this (s) while a joint moves more than
    # `boom_frozen_motion_rad`: a walking robot's hip never stands that still.
    boom_frozen_s: float = 10.0e-3
    boom_frozen_motion_rad: float = 5.0e-3
    # The start waits this long for every drive and the boom node (s).
    startup_timeout_s: float = 0.5
    # Largest change of a joint angle between replies beyond what the
    # velocity range allows; more is an implausible (corrupt) reply (rad).
    position_jump_rad: float = 0.05
    # A reply whose joint torque exceeds this multiple of the drive's
    # max_torque_Nm (never commanded) is a fault.
    max_reply_torque_ratio: float = 1.5
    # A torque command beyond this multiple of the drive's max_torque_Nm is
    # a controller fault (the run stops, it is not sent); below, commands are
    # clamped to max_torque_Nm.
    max_command_ratio: float = 2.0
    # Replies carry no sequence number: each drive's are paired with its
    # frames in order. More than this many replies in a row from one drive
    # after their tick's `reply_deadline_s` is a fault of that drive (the
    # controller would act on readings that many periods old; a reply lost
    # looks like a drive one period late from then on, and ends the run too).
    max_late_replies: int = 3
    # More than this many commands in a row that one drive answers more than
    # once is a fault of that drive.
    max_double_replies: int = 3
    # More deadline misses than this in a row (a tick that ends after the
    # next one's slot) is a loop overrun (real time only).
    max_missed_ticks: int = 3
    # A tick that starts later than this after its slot is a loop overrun
    # (s, real time only).
    max_lateness_s: float = 5.0e-3
    # The safe stop retries its frames and waits for the drives to confirm
    # "exit motor mode" this long (s); drives unconfirmed then are named.
    stop_deadline_s: float = 20.0e-3


@dataclasses.dataclass
class DropReplies:
    """The drive (every drive if joint is empty) loses a share of its replies."""

    joint: str = ""
    # Share of the replies lost (0 to 1).
    share: float = 0.5
    # Emulated time the fault starts (s).
    start_s: float = 0.0


@dataclasses.dataclass
class DelayReplies:
    """The drive (every drive if joint is empty) answers late."""

    joint: str = ""
    # Wall-clock delay of every reply (s).
    delay_s: float = non_negative(0.1)
    # Emulated time the fault starts (s).
    start_s: float = 0.0


@dataclasses.dataclass
class DoubleReplies:
    """The drive (every drive if joint is empty) answers every frame twice."""

    joint: str = ""
    # Emulated time the fault starts (s).
    start_s: float = 0.0


@dataclasses.dataclass
class StopDrive:
    """The drive goes silent and limp."""

    joint: str = "k_l"
    # Emulated time the fault starts (s).
    start_s: float = 0.0


@dataclasses.dataclass
class CorruptBytes:
    """Random data bytes in the drive's replies."""

    joint: str = "k_l"
    # Share of the replies corrupted (0 to 1).
    share: float = 1.0
    # The first byte corrupted, to the last: 1 (position, velocity and
    # torque) or 3 (velocity and torque only).
    first_byte: int = 1
    # Emulated time the fault starts (s).
    start_s: float = 0.0


@dataclasses.dataclass
class WrongId:
    """The drive answers with another id in byte 0."""

    joint: str = "k_l"
    # The id it answers with.
    answer_id: int = 9
    # Emulated time the fault starts (s).
    start_s: float = 0.0


@dataclasses.dataclass
class PositionOutOfRange:
    """The drive's reported position drifts away until beyond the joint's limits."""

    joint: str = "k_l"
    # Drift of the reported joint angle (rad/s), slow enough to look plausible.
    drift_rad_per_s: float = 5.0
    # Emulated time the fault starts (s).
    start_s: float = 0.0


@dataclasses.dataclass
class StopBoom:
    """The boom node goes silent."""

    # Emulated time the fault starts (s).
    start_s: float = 0.0


@dataclasses.dataclass
class FreezeBoom:
    """The boom node repeats its last frame."""

    # Emulated time the fault starts (s).
    start_s: float = 0.0


@dataclasses.dataclass
class ErrorFrame:
    """An error frame on the bus (a controller error, as socketcan reports it)."""

    # Index of the bus.
    bus: int = 0
    # Emulated time it is sent (s).
    start_s: float = 0.0


@dataclasses.dataclass
class BusOff:
    """A bus-off error frame, then nothing the emulator sends gets through."""

    # Index of the bus.
    bus: int = 0
    # Emulated time it happens (s).
    start_s: float = 0.0


Fault = typing.Union[
    DropReplies,
    DelayReplies,
    DoubleReplies,
    StopDrive,
    CorruptBytes,
    WrongId,
    PositionOutOfRange,
    StopBoom,
    FreezeBoom,
    ErrorFrame,
    BusOff,
]


@dataclasses.dataclass
class Scheduling:
    """Where the OS runs a real-time loop's thread (`hardware.scheduling`).

    Applied in real time only, for the run's loop; refused (no CAP_SYS_NICE),
    the run goes on as before, with a warning.
    """

    # SCHED_FIFO priority (1-99): the loop preempts every normal process
    # the moment it is due; 0 leaves the OS's default policy.
    fifo_priority: int = 0
    # The CPUs it may run on, e.g. [0] (empty: any).
    cpus: typing.List[int] = dataclasses.field(default_factory=list)
    # Those CPUs poll instead of halting when idle, for the run (a VM's
    # halted CPU may wake milliseconds late; needs root and `cpus`; the
    # control loop's only; see `hardware.scheduling`).
    poll_idle: bool = False


@dataclasses.dataclass
class Emulation:
    """The wire-level emulator (`saurian emulate`, `saurian hardware --emulate`)."""

    # Faults it injects, e.g. `[!StopDrive {joint: k_l, start_s: 0.5}]`.
    faults: typing.List[Fault] = dataclasses.field(default_factory=list)
    # Seed of the random choices of the faults.
    seed: int = 0
    # Where its clock's thread runs, free running (the robot's drives have
    # processors of their own; the emulator shares the host's).
    scheduling: Scheduling = dataclasses.field(default_factory=Scheduling)


@dataclasses.dataclass
class CanHardware:
    """The robot over CAN: buses, drives, boom node, watchdog and capture.

    A scenario's `station: !CanHardware {...}`: `saurian hardware` runs the
    walk on it, and the scenario's `plant` is the robot its emulator (and
    `saurian walk`) simulates.
    """

    # The buses, with the drives split between them.
    buses: typing.List[CanBus] = dataclasses.field(default_factory=lambda: [CanBus()])
    # One drive per joint.
    drives: typing.List[Drive] = dataclasses.field(default_factory=_default_drives)
    boom: BoomNode = dataclasses.field(default_factory=BoomNode)
    # The host's CAN id (the drives' replies carry it).
    host_id: int = 0
    watchdog: Watchdog = dataclasses.field(default_factory=Watchdog)
    # Pacing of the run against the wall clock: 1 on a robot (tick k starts
    # at t0 + k period / rate; the emulator steps its plant by the wall
    # clock), 0 as fast as the replies come (lockstep: the emulator steps
    # once per command set; for tests and slow machines).
    realtime_rate: float = 1.0
    # File name of the bus capture in the run's folder: .log (candump) or
    # .blf (Vector); empty writes none.
    capture_file: str = "can.log"
    # Bus load above which the plan warns (share of the bit rate).
    max_bus_load: float = 0.7
    # Where the control loop's thread runs, in real time.
    scheduling: Scheduling = dataclasses.field(default_factory=Scheduling)
    emulator: Emulation = dataclasses.field(default_factory=Emulation)


def _range_ok(values) -> bool:
    return len(values) == 2 and values[0] < values[1]


def check_hardware(config: CanHardware, *, period_s: float) -> None:
    """Raises ScenarioError naming the first inconsistent field of the station.

    `period_s` is the control period (`controller.period_s`).
    """

    def bad(field, why):
        raise ScenarioError(f"field 'station.{field}': {why}")

    if not config.buses:
        bad("buses", "needs at least one bus")
    known = {*can.interfaces.VALID_INTERFACES, loopback.INTERFACE, inline.INTERFACE}
    for i, bus in enumerate(config.buses):
        if bus.interface not in known:
            bad(
                f"buses[{i}].interface",
                f"{bus.interface!r} is not an interface python-can knows "
                f"(one of {', '.join(sorted(known))})",
            )
    drives = {}
    for i, drive in enumerate(config.drives):
        where = f"drives[{i}]"
        if drive.joint not in JOINTS:
            bad(f"{where}.joint", f"{drive.joint!r} is not one of {', '.join(JOINTS)}")
        if drive.joint in drives:
            bad(f"{where}.joint", f"{drive.joint} has two drives")
        drives[drive.joint] = drive
        if not 0 < drive.drive_id <= 0x7FF or drive.drive_id in (
            config.host_id,
            config.boom.frame_id,
        ):
            bad(f"{where}.drive_id", f"{drive.drive_id} is not a free 11-bit id")
        if drive.direction not in (-1, 1):
            bad(f"{where}.direction", f"must be +1 or -1, got {drive.direction}")
        if drive.gear_ratio <= 0:
            bad(f"{where}.gear_ratio", f"must be positive, got {drive.gear_ratio}")
        if drive.max_torque_Nm <= 0:
            bad(f"{where}.max_torque_Nm", f"must be positive, got {drive.max_torque_Nm}")
        if drive.max_rate_rad_per_s <= 0:
            bad(f"{where}.max_rate_rad_per_s", "must be positive")
        if not _range_ok(drive.limits_rad):
            bad(f"{where}.limits_rad", f"needs [lo, hi] with lo < hi, got {drive.limits_rad}")
        for f in dataclasses.fields(DriveRanges):
            if not _range_ok(getattr(drive.ranges, f.name)):
                bad(f"{where}.ranges.{f.name}", "needs [lo, hi] with lo < hi")
    ids = [d.drive_id for d in config.drives]
    if len(set(ids)) != len(ids):
        bad("drives", f"drive ids must differ, got {ids}")
    if sorted(drives) != sorted(JOINTS):
        bad("drives", f"needs one drive for each of {', '.join(JOINTS)}")
    placed = [j for bus in config.buses for j in bus.drives]
    if sorted(placed) != sorted(JOINTS):
        bad("buses", f"every joint's drive must be on exactly one bus, got {placed}")
    if not 0 <= config.boom.bus < len(config.buses):
        bad("boom.bus", f"no bus {config.boom.bus} (there are {len(config.buses)})")
    if config.boom.rate_cutoff_Hz <= 0:
        bad("boom.rate_cutoff_Hz", "must be positive")
    watchdog = config.watchdog
    for f in dataclasses.fields(Watchdog):
        if getattr(watchdog, f.name) <= 0:
            bad(f"watchdog.{f.name}", "must be positive")
    for name in ("max_command_ratio", "max_reply_torque_ratio"):
        if getattr(watchdog, name) < 1:
            bad(f"watchdog.{name}", f"must be at least 1, got {getattr(watchdog, name)}")
    if config.realtime_rate < 0:
        bad("realtime_rate", "must not be negative")
    if config.realtime_rate > 0 and watchdog.reply_deadline_s >= period_s / config.realtime_rate:
        bad(
            "watchdog.reply_deadline_s",
            f"{watchdog.reply_deadline_s * 1e3:g} ms is not shorter than the control period "
            f"({period_s / config.realtime_rate * 1e3:g} ms of wall time at real-time rate "
            f"{config.realtime_rate:g}): a tick could not fit its own slot",
        )
    if config.capture_file and not config.capture_file.endswith((".log", ".blf")):
        bad("capture_file", f"{config.capture_file!r}: use a .log or .blf name")
    cpus = os.cpu_count() or 1
    for where, scheduling in (("scheduling", config.scheduling),
                              ("emulator.scheduling", config.emulator.scheduling)):  # fmt: skip
        if not 0 <= scheduling.fifo_priority <= 99:
            bad(
                f"{where}.fifo_priority", f"must be 0 (off) or 1-99, got {scheduling.fifo_priority}"
            )
        wrong = [c for c in scheduling.cpus if not 0 <= c < cpus]
        if wrong:
            bad(f"{where}.cpus", f"{wrong}: this machine has CPUs 0-{cpus - 1}")
        if scheduling.poll_idle and not scheduling.cpus:
            bad(
                f"{where}.poll_idle",
                "needs `cpus`: every CPU polling would keep the whole machine busy",
            )
    if config.emulator.scheduling.poll_idle:
        bad(
            "emulator.scheduling.poll_idle",
            "is the control loop's only (`scheduling.poll_idle`): the emulator's CPU is "
            "left to halt, since a VM with every CPU busy may be held up by its host",
        )
    for i, fault in enumerate(config.emulator.faults):
        joint = getattr(fault, "joint", "")
        if joint and joint not in JOINTS:
            bad(f"emulator.faults[{i}].joint", f"{joint!r} is not one of {', '.join(JOINTS)}")
        if not 0 <= getattr(fault, "bus", 0) < len(config.buses):
            bad(f"emulator.faults[{i}].bus", f"no bus {fault.bus}")
        if getattr(fault, "first_byte", 1) not in (1, 3):
            bad(f"emulator.faults[{i}].first_byte", "must be 1 or 3")


def drive_of(config: CanHardware, joint: str) -> Drive:
    """The drive of a joint."""
    return next(d for d in config.drives if d.joint == joint)


def bus_of(config: CanHardware, joint: str) -> int:
    """Index of the bus a joint's drive is on."""
    return next(i for i, bus in enumerate(config.buses) if joint in bus.drives)
