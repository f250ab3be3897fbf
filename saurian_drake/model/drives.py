"""The robot's drives: the MIT-mode law, a drive's motor side against its
joint, and the resolution of what the robot's CAN nodes report.

A drive in MIT mode (the open Mini Cheetah motor-controller firmware, also
spoken by T-Motor/CubeMars AK drives) applies, at its own rate, on its own
position q and rate q̇ (motor side),

    τ = clamp(kp·(q_des - q) + kd·(q̇_des - q̇) + τ_ff, τ_lo, τ_hi)

`mit_torque` is that law, evaluated in that order, for one drive (floats) or
several at once (arrays); `MitCommand` is its set point (q_des, q̇_des, kp,
kd, τ_ff), as a command frame carries it. The simulated drives' own rate
loop (`systems.actuators`), the emulated drives (`systems.emulator`) and the
CAN command (`systems.hardware.protocol`) all use them.

A drive's motor side and its joint are related by its direction s (±1), its
gear ratio G (motor turns per joint turn) and its zero offset:

    joint angle  = s·motor position / G + zero offset
    joint rate   = s·motor velocity / G
    joint torque = s·G·motor torque

(`DriveScale`), so the law holds on the joint side too, with kp and kd
times G², q̇_des times s/G, τ_ff and the torque range times s·G: the
simulation evaluates it there.

A command frame carries position in 16 bits and velocity, kp, kd and torque
in 12 each, over value ranges the firmware is built with (those of the
AK80-9 below are the defaults of `hardware.config.DriveRanges`); the boom
node reports whole units of its own.
"""

import dataclasses

import numpy as np

# Bits of a command's and a reply's fields.
POSITION_BITS = 16
FIELD_BITS = 12  # velocity, kp, kd, torque

# The AK80-9's ranges [lo, hi] of the fields (motor side).
POSITION_RANGE_RAD = (-12.5, 12.5)
VELOCITY_RANGE_RAD_PER_S = (-25.64, 25.64)
KP_RANGE_NM_PER_RAD = (0.0, 500.0)
KD_RANGE_NMS_PER_RAD = (0.0, 5.0)
TORQUE_RANGE_NM = (-18.0, 18.0)

# The boom node's units: hip travel along the boom (a 32-bit count), hip
# height and torso pitch (16 bits each).
BOOM_TRAVEL_M = 1e-5
BOOM_HEIGHT_M = 1e-4
BOOM_PITCH_RAD = 1e-4


@dataclasses.dataclass(frozen=True)
class MitCommand:
    """The law's set point (motor side in a frame): t = kp (p - p_m) + kd (v - v_m) + torque.

    The fields are numbers, or arrays of one entry per drive.
    """

    position_rad: float = 0.0
    velocity_rad_per_s: float = 0.0
    kp_Nm_per_rad: float = 0.0
    kd_Nms_per_rad: float = 0.0
    torque_Nm: float = 0.0


def mit_torque(command: MitCommand, position, velocity, torque_range):
    """The torque (N·m) of the MIT law under `command` at the drive's
    `position` (rad) and `velocity` (rad/s), clamped to `torque_range`
    ([lo, hi], N·m): numbers or arrays (one entry per drive)."""
    c = command
    torque = (
        c.kp_Nm_per_rad * (c.position_rad - position)
        + c.kd_Nms_per_rad * (c.velocity_rad_per_s - velocity)
        + c.torque_Nm
    )
    lo, hi = torque_range
    return np.minimum(np.maximum(torque, lo), hi)


class DriveScale:
    """One drive's map between its motor side and its joint (SI, see the module)."""

    def __init__(self, direction: int = 1, gear_ratio: float = 1.0, zero_offset_rad: float = 0.0):
        self.sign = float(direction)
        self.gear = float(gear_ratio)
        self.zero_offset_rad = zero_offset_rad

    def joint_angle(self, motor_position_rad: float) -> float:
        return self.sign * motor_position_rad / self.gear + self.zero_offset_rad

    def joint_rate(self, motor_velocity_rad_per_s: float) -> float:
        return self.sign * motor_velocity_rad_per_s / self.gear

    def joint_torque(self, motor_torque_Nm: float) -> float:
        return self.sign * self.gear * motor_torque_Nm

    def joint_gain(self, motor_gain: float) -> float:
        """A joint-side kp (N·m/rad) or kd (N·m·s/rad) of a motor-side one: G²·k."""
        return self.gear**2 * motor_gain

    def motor_position(self, joint_angle_rad: float) -> float:
        return self.sign * self.gear * (joint_angle_rad - self.zero_offset_rad)

    def motor_velocity(self, joint_rate_rad_per_s: float) -> float:
        return self.sign * self.gear * joint_rate_rad_per_s

    def motor_torque(self, joint_torque_Nm: float) -> float:
        return joint_torque_Nm / (self.sign * self.gear)

    def motor_gain(self, joint_gain: float) -> float:
        """A motor-side kp or kd of a joint-side one: k / G²."""
        return joint_gain / self.gear**2
