"""The MIT drive law once (`model.drives`), and its three users agreeing:
the simulated drives' rate loop, the emulated drives and the CAN command."""

import dataclasses

import numpy as np
import pytest

from saurian_drake.model import drives
from saurian_drake.model.drives import DriveScale, MitCommand, mit_torque
from saurian_drake.systems.actuators import Actuators, DriveForces
from saurian_drake.systems.emulator.plant import EmulatedDrive, joint_torques
from saurian_drake.systems.hardware.config import JOINTS, CanHardware, DriveRanges
from saurian_drake.systems.hardware.protocol import JointScale, decode_command

RANGE = (-18.0, 18.0)


def test_the_law_is_kp_error_plus_kd_error_plus_feedforward_in_that_order():
    rng = np.random.default_rng(0)
    for p_des, v_des, kp, kd, t, p, v in rng.normal(size=(50, 7)):
        c = MitCommand(p_des, v_des, abs(kp), abs(kd), t)
        expected = abs(kp) * (p_des - p) + abs(kd) * (v_des - v) + t
        assert mit_torque(c, p, v, RANGE) == expected  # bit for bit
    # Arrays: one entry per drive, each bit for bit the number's.
    fields = rng.normal(size=(5, 4))
    p, v = rng.normal(size=(2, 4))
    batch = mit_torque(MitCommand(*fields), p, v, RANGE)
    for i in range(4):
        one = mit_torque(MitCommand(*fields[:, i]), p[i], v[i], RANGE)
        assert batch[i] == one


def test_the_law_is_clamped_to_the_torque_range():
    push = MitCommand(kp_Nm_per_rad=100.0, position_rad=1.0)
    assert mit_torque(push, 0.0, 0.0, RANGE) == 18.0
    assert mit_torque(push, 2.0, 0.0, RANGE) == -18.0
    assert mit_torque(push, 0.95, 0.0, RANGE) == pytest.approx(5.0)
    np.testing.assert_array_equal(
        mit_torque(MitCommand(torque_Nm=np.array([-30.0, 1.0, 30.0])), 0.0, 0.0, (-2.0, 3.0)),
        [-2.0, 1.0, 3.0],
    )


def test_the_law_holds_on_the_joint_side():
    """Through a gear G and a direction s: kp and kd times G², the set
    point's rate times s/G, the torque times s·G."""
    scale = DriveScale(direction=-1, gear_ratio=9.0, zero_offset_rad=0.3)
    rng = np.random.default_rng(1)
    for p_des, v_des, kp, kd, t, q, w in rng.normal(size=(20, 7)):
        kp, kd = abs(kp), abs(kd)
        motor = MitCommand(p_des, v_des, kp, kd, t)
        joint = MitCommand(
            scale.joint_angle(p_des),
            scale.joint_rate(v_des),
            scale.joint_gain(kp),
            scale.joint_gain(kd),
            scale.joint_torque(t),
        )
        at_motor = mit_torque(motor, scale.motor_position(q), scale.motor_velocity(w), (-1e9, 1e9))
        at_joint = mit_torque(joint, q, w, (-1e9, 1e9))
        assert scale.joint_torque(at_motor) == pytest.approx(at_joint, rel=1e-12, abs=1e-9)
    assert scale.motor_gain(scale.joint_gain(0.7)) == pytest.approx(0.7)
    assert scale.joint_angle(scale.motor_position(0.4)) == pytest.approx(0.4)
    assert scale.motor_torque(scale.joint_torque(1.5)) == pytest.approx(1.5)


def test_the_ranges_are_the_configurations_defaults():
    """The simulation quantizes over `model.drives`' ranges; the CAN
    configuration's defaults are the same drive's."""
    defaults = DriveRanges()
    assert tuple(defaults.position_rad) == drives.POSITION_RANGE_RAD
    assert tuple(defaults.velocity_rad_per_s) == drives.VELOCITY_RANGE_RAD_PER_S
    assert tuple(defaults.kp_Nm_per_rad) == drives.KP_RANGE_NM_PER_RAD
    assert tuple(defaults.kd_Nms_per_rad) == drives.KD_RANGE_NMS_PER_RAD
    assert tuple(defaults.torque_Nm) == drives.TORQUE_RANGE_NM


def _simulated_drive_torques(torque, rate_command, rate, kd, limit):
    """The simulated drives' applied torques (joint side), from `DriveForces`."""
    dut = DriveForces(
        num_positions=4,
        num_velocities=4,
        coulomb=[],
        transmission=[],
        a=Actuators(),
        drive=(np.arange(4), kd, limit),
    )
    context = dut.CreateDefaultContext()
    dut.GetInputPort("state").FixValue(context, np.concatenate([np.zeros(4), rate]))
    dut.GetInputPort("torque_command").FixValue(context, torque)
    dut.GetInputPort("drive_velocity").FixValue(context, rate_command)
    return dut.GetOutputPort("drive_torque").Eval(context)


def test_the_simulated_emulated_and_commanded_drives_apply_the_same_torque():
    """A joint-side torque and drive loop (kd, the measured rate) sent as the
    CAN command, decoded by an emulated drive with a gear and a reversed
    direction, applies at each motor rate what the simulated drive applies
    at that joint rate, within the frame's quantization, below the
    saturations (the simulation's is the controller's torque limit, a
    drive's its firmware's torque range)."""
    config = CanHardware()
    config.drives = [
        dataclasses.replace(d, gear_ratio=3.0, direction=-1 if i % 2 else 1)
        for i, d in enumerate(config.drives)
    ]
    emulated = [EmulatedDrive(j, config) for j in JOINTS]
    torque = np.array([1.2, -0.8, 2.5, -3.0])
    measured = np.array([0.7, -0.3, 1.5, 0.0])
    kd, limit = 9.0, 5.0
    for drive in emulated:
        i = drive.index
        frame = drive.scale.torque_command(torque[i], measured[i], kd)
        drive.command = decode_command(frame, drive.scale.drive.ranges)
        drive.motor_mode = True
    for rate in (measured, measured + 0.05, measured - 0.1):
        x = np.zeros(14)
        x[10:14] = rate
        simulated = _simulated_drive_torques(torque, measured, rate, kd, limit)
        np.testing.assert_allclose(joint_torques(emulated, x), simulated, atol=0.06)
        np.testing.assert_array_equal(simulated, torque + kd * (measured - rate))
    saturated = _simulated_drive_torques(torque, measured, measured - 1.0, kd, limit)
    np.testing.assert_array_equal(saturated, np.clip(torque + kd, -limit, limit))


def test_the_can_command_is_the_laws_set_point_on_the_motor_side():
    scale = JointScale(dataclasses.replace(CanHardware().drives[0], gear_ratio=3.0, direction=-1))
    command = decode_command(scale.torque_command(1.2, 0.7, 9.0), scale.drive.ranges)
    assert command.kp_Nm_per_rad == 0.0
    assert command.kd_Nms_per_rad == pytest.approx(scale.motor_gain(9.0), abs=5 / 4095)
    assert command.velocity_rad_per_s == pytest.approx(scale.motor_velocity(0.7), abs=0.01)
    assert scale.joint_torque(command.torque_Nm) == pytest.approx(1.2, abs=0.03)
