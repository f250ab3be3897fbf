"""The frames on the robot's CAN buses: pure encode and decode, no I/O.

MIT mode (the open Mini Cheetah motor-controller firmware, also spoken by
T-Motor/CubeMars AK drives), see shared/notes/can-bus.md:

- command, host to drive, id = the drive's id, 8 bytes, big-endian bit
  packing: p 16 bits, v 12, kp 12, kd 12, t 12;
- reply, drive to host (id = the host's), 6 bytes: the drive's id, p 16
  bits, v 12, t 12;
- special frames FF FF FF FF FF FF FF FC / FD / FE: enter motor mode, exit
  it, set the current position as zero.

A field of n bits over [lo, hi] carries u = round((x - lo)(2^n - 1)/(hi - lo))
(halves round up), clamped to [0, 2^n - 1]. A command whose p, v, kp and kd
are all at their top codes has its torque code clamped to 0xFFB, so that it
never reads as a special frame.

The boom node (standard id 0x0B0) broadcasts 8 little-endian bytes: int32
hip travel along the boom (1e-5 m), int16 hip height (1e-4 m), int16 torso
pitch (1e-4 rad).

The command carries the set point of the drive's law (`model.drives`:
`MitCommand`, the law `mit_torque`, the fields' bits and the boom node's
units are defined there). `JointScale` relates a drive's motor side to its
joint (`model.drives.DriveScale`, built from the drive's configuration).
"""

import dataclasses
import math
import struct

from saurian_drake.model.drives import (
    BOOM_HEIGHT_M,
    BOOM_PITCH_RAD,
    BOOM_TRAVEL_M,
    FIELD_BITS,
    POSITION_BITS,
    DriveScale,
    MitCommand,
)
from saurian_drake.systems.hardware.config import Drive, DriveRanges

ENTER_MOTOR_MODE = bytes([0xFF] * 7 + [0xFC])
EXIT_MOTOR_MODE = bytes([0xFF] * 7 + [0xFD])
SET_ZERO = bytes([0xFF] * 7 + [0xFE])
SPECIAL_FRAMES = {ENTER_MOTOR_MODE: "enter", EXIT_MOTOR_MODE: "exit", SET_ZERO: "zero"}

COMMAND_LENGTH = 8
REPLY_LENGTH = 6
BOOM_LENGTH = 8
# The torque code of a command whose other fields are all at their top.
_TOP_TORQUE_CODE = 0xFFB

# Error classes in an error frame's id, as socketcan reports them
# (linux/can/error.h): a controller problem, bus-off.
CAN_ERR_CRTL = 0x04
CAN_ERR_BUSOFF = 0x40

# Boom frame: the struct layout of its three fields.
_BOOM = struct.Struct("<ihh")


def float_to_uint(x: float, lo: float, hi: float, bits: int) -> int:
    """The n-bit code of x over [lo, hi], clamped."""
    top = (1 << bits) - 1
    code = math.floor((x - lo) * top / (hi - lo) + 0.5)
    return min(max(code, 0), top)


def uint_to_float(code: int, lo: float, hi: float, bits: int) -> float:
    """The value of an n-bit code over [lo, hi]."""
    return lo + code * (hi - lo) / ((1 << bits) - 1)


@dataclasses.dataclass(frozen=True)
class MitReply:
    """A drive's state in motor units."""

    drive_id: int
    position_rad: float
    velocity_rad_per_s: float
    torque_Nm: float


@dataclasses.dataclass(frozen=True)
class BoomPose:
    """The boom node's reading."""

    hip_travel_m: float
    hip_height_m: float
    torso_pitch_rad: float


def encode_command(command: MitCommand, ranges: DriveRanges) -> bytes:
    p = float_to_uint(command.position_rad, *ranges.position_rad, POSITION_BITS)
    v = float_to_uint(command.velocity_rad_per_s, *ranges.velocity_rad_per_s, FIELD_BITS)
    kp = float_to_uint(command.kp_Nm_per_rad, *ranges.kp_Nm_per_rad, FIELD_BITS)
    kd = float_to_uint(command.kd_Nms_per_rad, *ranges.kd_Nms_per_rad, FIELD_BITS)
    t = float_to_uint(command.torque_Nm, *ranges.torque_Nm, FIELD_BITS)
    if p == 0xFFFF and v == kp == kd == 0xFFF:
        t = min(t, _TOP_TORQUE_CODE)
    return bytes(
        [
            p >> 8,
            p & 0xFF,
            v >> 4,
            ((v & 0xF) << 4) | (kp >> 8),
            kp & 0xFF,
            kd >> 4,
            ((kd & 0xF) << 4) | (t >> 8),
            t & 0xFF,
        ]
    )


def decode_command(data: bytes, ranges: DriveRanges) -> MitCommand:
    """The command in an 8-byte frame (the drive's side; not a special frame)."""
    if len(data) != COMMAND_LENGTH:
        raise ValueError(f"a command has {COMMAND_LENGTH} bytes, got {len(data)}")
    p = (data[0] << 8) | data[1]
    v = (data[2] << 4) | (data[3] >> 4)
    kp = ((data[3] & 0xF) << 8) | data[4]
    kd = (data[5] << 4) | (data[6] >> 4)
    t = ((data[6] & 0xF) << 8) | data[7]
    return MitCommand(
        uint_to_float(p, *ranges.position_rad, POSITION_BITS),
        uint_to_float(v, *ranges.velocity_rad_per_s, FIELD_BITS),
        uint_to_float(kp, *ranges.kp_Nm_per_rad, FIELD_BITS),
        uint_to_float(kd, *ranges.kd_Nms_per_rad, FIELD_BITS),
        uint_to_float(t, *ranges.torque_Nm, FIELD_BITS),
    )


def encode_reply(reply: MitReply, ranges: DriveRanges) -> bytes:
    p = float_to_uint(reply.position_rad, *ranges.position_rad, POSITION_BITS)
    v = float_to_uint(reply.velocity_rad_per_s, *ranges.velocity_rad_per_s, FIELD_BITS)
    t = float_to_uint(reply.torque_Nm, *ranges.torque_Nm, FIELD_BITS)
    return bytes(
        [
            reply.drive_id & 0xFF,
            p >> 8,
            p & 0xFF,
            v >> 4,
            ((v & 0xF) << 4) | (t >> 8),
            t & 0xFF,
        ]
    )


def reply_drive_id(data: bytes) -> int:
    """The drive id a reply names (byte 0)."""
    return data[0]


def decode_reply(data: bytes, ranges: DriveRanges) -> MitReply:
    if len(data) != REPLY_LENGTH:
        raise ValueError(f"a reply has {REPLY_LENGTH} bytes, got {len(data)}")
    p = (data[1] << 8) | data[2]
    v = (data[3] << 4) | (data[4] >> 4)
    t = ((data[4] & 0xF) << 8) | data[5]
    return MitReply(
        data[0],
        uint_to_float(p, *ranges.position_rad, POSITION_BITS),
        uint_to_float(v, *ranges.velocity_rad_per_s, FIELD_BITS),
        uint_to_float(t, *ranges.torque_Nm, FIELD_BITS),
    )


def special_frame(data: bytes) -> str | None:
    """ "enter", "exit" or "zero" for a special frame, else None."""
    return SPECIAL_FRAMES.get(bytes(data))


def _clamped(x: float, unit: float, bits: int) -> int:
    limit = (1 << (bits - 1)) - 1
    return min(max(math.floor(x / unit + 0.5), -limit - 1), limit)


def encode_boom(pose: BoomPose) -> bytes:
    return _BOOM.pack(
        _clamped(pose.hip_travel_m, BOOM_TRAVEL_M, 32),
        _clamped(pose.hip_height_m, BOOM_HEIGHT_M, 16),
        _clamped(pose.torso_pitch_rad, BOOM_PITCH_RAD, 16),
    )


def decode_boom(data: bytes) -> BoomPose:
    if len(data) != BOOM_LENGTH:
        raise ValueError(f"a boom frame has {BOOM_LENGTH} bytes, got {len(data)}")
    travel, height, pitch = _BOOM.unpack(bytes(data))
    return BoomPose(travel * BOOM_TRAVEL_M, height * BOOM_HEIGHT_M, pitch * BOOM_PITCH_RAD)


class JointScale(DriveScale):
    """One drive's map between its joint (SI, joint side) and its frames."""

    def __init__(self, drive: Drive):
        super().__init__(drive.direction, drive.gear_ratio, drive.zero_offset_rad)
        self.drive = drive
        lo, hi = drive.ranges.torque_Nm
        # The joint torques the drive can produce, within the configured maximum.
        ends = sorted(self.joint_torque(t) for t in (lo, hi))
        self.torque_limits_Nm = (
            max(ends[0], -drive.max_torque_Nm),
            min(ends[1], drive.max_torque_Nm),
        )
        self.max_rate_rad_per_s = max(map(abs, drive.ranges.velocity_rad_per_s)) / self.gear

    def clamp_torque(self, joint_torque_Nm: float) -> float:
        lo, hi = self.torque_limits_Nm
        return min(max(joint_torque_Nm, lo), hi)

    def torque_command(
        self,
        joint_torque_Nm: float,
        joint_rate_rad_per_s: float = 0.0,
        kd_Nms_per_rad: float = 0.0,
    ) -> bytes:
        """A torque command (kp = 0), joint side, the torque clamped to the
        joint's limits: the set point of the drive's law (`model.drives`)
        on its motor side. With kd > 0 (N·m·s/rad) the drive closes its own
        rate loop, τ + kd·(q̇ - q̇_motor) at its own rate: with
        `joint_rate_rad_per_s` the rate the host last measured, it applies τ
        at that state and damps any departure from it within the period
        (`controller.drive_damping_Nms_per_rad`). With kd = 0: a pure torque
        command (kp = kd = 0, v = 0)."""
        command = MitCommand(
            velocity_rad_per_s=self.motor_velocity(joint_rate_rad_per_s) if kd_Nms_per_rad else 0.0,
            kd_Nms_per_rad=self.motor_gain(kd_Nms_per_rad),
            torque_Nm=self.motor_torque(self.clamp_torque(joint_torque_Nm)),
        )
        return encode_command(command, self.drive.ranges)
