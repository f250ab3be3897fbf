"""The CAN frames: round trips, the special-frame clamp, hand-worked bytes, the DBC."""

import re
from pathlib import Path

import cantools
import numpy as np
import pytest

from saurian_drake.errors import ScenarioError
from saurian_drake.systems.hardware.budget import bus_loads, frame_bits, overloaded
from saurian_drake.systems.hardware.config import (
    CanBus,
    CanHardware,
    CorruptBytes,
    Drive,
    DriveRanges,
    check_hardware,
)
from saurian_drake.systems.hardware.protocol import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    SET_ZERO,
    BoomPose,
    JointScale,
    MitCommand,
    MitReply,
    decode_boom,
    decode_command,
    decode_reply,
    encode_boom,
    encode_command,
    encode_reply,
    float_to_uint,
    special_frame,
    uint_to_float,
)

DBC = Path(__file__).resolve().parent.parent / "diagrams" / "saurian.dbc"
RANGES = DriveRanges()
# (field of MitCommand, its range, its bits)
COMMAND_FIELDS = [
    ("position_rad", RANGES.position_rad, 16),
    ("velocity_rad_per_s", RANGES.velocity_rad_per_s, 12),
    ("kp_Nm_per_rad", RANGES.kp_Nm_per_rad, 12),
    ("kd_Nms_per_rad", RANGES.kd_Nms_per_rad, 12),
    ("torque_Nm", RANGES.torque_Nm, 12),
]
REPLY_FIELDS = [
    f for f in COMMAND_FIELDS if f[0] in ("position_rad", "velocity_rad_per_s", "torque_Nm")
]


def _step(lo, hi, bits):
    return (hi - lo) / ((1 << bits) - 1)


def _middle():
    return MitCommand(0.0, 0.0, 250.0, 2.5, 0.0)


@pytest.mark.parametrize("name, span, bits", COMMAND_FIELDS, ids=[f[0] for f in COMMAND_FIELDS])
def test_command_round_trip_across_each_field(name, span, bits):
    lo, hi = span
    for x in np.linspace(lo, hi, 2001):
        fields = dict(_middle().__dict__, **{name: x})
        decoded = decode_command(encode_command(MitCommand(**fields), RANGES), RANGES)
        assert abs(getattr(decoded, name) - x) <= _step(lo, hi, bits) / 2 + 1e-12
        for other in fields:  # the other fields are untouched by this one
            if other != name:
                assert getattr(decoded, other) == pytest.approx(
                    fields[other], abs=_step(0, 500, 12)
                )
    # Beyond the range, the field clamps to its ends.
    for x, end in ((lo - 1.0, lo), (hi + 1.0, hi)):
        fields = dict(_middle().__dict__, **{name: x})
        decoded = decode_command(encode_command(MitCommand(**fields), RANGES), RANGES)
        assert getattr(decoded, name) == pytest.approx(end)


@pytest.mark.parametrize("name, span, bits", REPLY_FIELDS, ids=[f[0] for f in REPLY_FIELDS])
def test_reply_round_trip_across_each_field(name, span, bits):
    lo, hi = span
    for drive_id, x in zip(range(256), np.linspace(lo, hi, 256)):
        fields = {"position_rad": 0.3, "velocity_rad_per_s": -1.0, "torque_Nm": 0.5, name: x}
        decoded = decode_reply(encode_reply(MitReply(drive_id, **fields), RANGES), RANGES)
        assert decoded.drive_id == drive_id
        assert abs(getattr(decoded, name) - x) <= _step(lo, hi, bits) / 2 + 1e-12


def test_codes_round_half_up_and_clamp():
    assert float_to_uint(0.0, -12.5, 12.5, 16) == 0x8000  # 32767.5 rounds up
    assert float_to_uint(-99.0, -12.5, 12.5, 16) == 0
    assert float_to_uint(99.0, -12.5, 12.5, 16) == 0xFFFF
    assert uint_to_float(0xFFF, 0.0, 5.0, 12) == 5.0


def test_boom_round_trip_and_clamp():
    for x, z, pitch in zip(
        np.linspace(-20.0, 20.0, 101), np.linspace(0.0, 3.0, 101), np.linspace(-3.0, 3.0, 101)
    ):
        pose = decode_boom(encode_boom(BoomPose(x, z, pitch)))
        assert abs(pose.hip_travel_m - x) <= 0.5e-5 + 1e-12
        assert abs(pose.hip_height_m - z) <= 0.5e-4 + 1e-12
        assert abs(pose.torso_pitch_rad - pitch) <= 0.5e-4 + 1e-12
    pose = decode_boom(encode_boom(BoomPose(1e6, -10.0, 10.0)))
    assert pose.hip_travel_m == pytest.approx((2**31 - 1) * 1e-5)
    assert pose.hip_height_m == pytest.approx(-32768e-4)
    assert pose.torso_pitch_rad == pytest.approx(32767e-4)


def test_special_frames():
    assert ENTER_MOTOR_MODE.hex(" ") == "ff ff ff ff ff ff ff fc"
    assert EXIT_MOTOR_MODE.hex(" ") == "ff ff ff ff ff ff ff fd"
    assert SET_ZERO.hex(" ") == "ff ff ff ff ff ff ff fe"
    assert [special_frame(f) for f in (ENTER_MOTOR_MODE, EXIT_MOTOR_MODE, SET_ZERO)] == [
        "enter",
        "exit",
        "zero",
    ]
    assert special_frame(bytes(8)) is None


def test_a_command_at_every_maximum_is_clamped_below_the_special_frames():
    top = MitCommand(12.5, 25.64, 500.0, 5.0, 18.0)
    data = encode_command(top, RANGES)
    assert data.hex(" ") == "ff ff ff ff ff ff ff fb"
    assert special_frame(data) is None
    # Even far beyond the ranges; the torque is then 4 codes below its top.
    assert encode_command(MitCommand(1e3, 1e3, 1e4, 1e3, 1e3), RANGES) == data
    assert decode_command(data, RANGES).torque_Nm == pytest.approx(18.0 - 4 * 36 / 4095)
    # Only when every other field is at its top: a top torque alone is kept.
    assert encode_command(MitCommand(torque_Nm=18.0), RANGES)[-2:].hex() == "0fff"
    almost = MitCommand(12.5, 25.64, 500.0, 4.999, 18.0)  # kd one code below
    assert encode_command(almost, RANGES).hex(" ") == "ff ff ff ff ff ff ef ff"


def test_command_bytes_hand_worked():
    # p = 0, v = 0, kp = kd = 0, t = 0 (the zero-torque command):
    # p: 12.5 * 65535 / 25 = 32767.5 -> 32768 = 0x8000
    # v: 25.64 * 4095 / 51.28 = 2047.5 -> 2048 = 0x800; t: 18 * 4095 / 36 -> 0x800
    assert encode_command(MitCommand(), RANGES).hex(" ") == "80 00 80 00 00 00 08 00"
    # p = 1 rad: 13.5 * 65535 / 25 = 35388.9 -> 35389 = 0x8A3D
    # v = -2 rad/s: 23.64 * 4095 / 51.28 = 1887.79 -> 1888 = 0x760
    # kp = 40: 40 * 4095 / 500 = 327.6 -> 328 = 0x148
    # kd = 1.2: 1.2 * 4095 / 5 = 982.8 -> 983 = 0x3D7
    # t = 2.5 N·m: 20.5 * 4095 / 36 = 2331.875 -> 2332 = 0x91C
    # bytes: 8A 3D | 76 | 0<<4 | 1 | 48 | 3D | 7<<4 | 9 | 1C
    command = MitCommand(1.0, -2.0, 40.0, 1.2, 2.5)
    assert encode_command(command, RANGES).hex(" ") == "8a 3d 76 01 48 3d 79 1c"


def test_reply_bytes_hand_worked():
    # Drive 3, p = -0.5 rad: 12 * 65535 / 25 = 31456.8 -> 31457 = 0x7AE1
    # v = 3 rad/s: 28.64 * 4095 / 51.28 = 2287.04 -> 2287 = 0x8EF
    # t = -1 N·m: 17 * 4095 / 36 = 1933.75 -> 1934 = 0x78E
    # bytes: 03 | 7A E1 | 8E | F<<4 | 7 | 8E
    data = bytes.fromhex("037ae18ef78e")
    assert encode_reply(MitReply(3, -0.5, 3.0, -1.0), RANGES) == data
    reply = decode_reply(data, RANGES)
    assert reply.drive_id == 3
    assert reply.position_rad == pytest.approx(-0.5, abs=_step(-12.5, 12.5, 16))
    assert reply.velocity_rad_per_s == pytest.approx(3.0, abs=_step(-25.64, 25.64, 12))
    assert reply.torque_Nm == pytest.approx(-1.0, abs=_step(-18, 18, 12))


def test_boom_bytes_hand_worked():
    # 1.23456 m = 123456 * 1e-5 = 0x0001E240 -> 40 E2 01 00 (little-endian)
    # 0.4321 m = 4321 * 1e-4 = 0x10E1 -> E1 10; -0.1 rad = -1000 = 0xFC18 -> 18 FC
    assert encode_boom(BoomPose(1.23456, 0.4321, -0.1)).hex(" ") == "40 e2 01 00 e1 10 18 fc"


def test_joint_scale_direction_gear_and_offset():
    drive = Drive(
        joint="k_r",
        drive_id=4,
        direction=-1,
        gear_ratio=6.0,
        zero_offset_rad=0.3,
        max_torque_Nm=5.0,
    )
    dut = JointScale(drive)
    # joint angle = direction * motor / gear + offset, and back.
    assert dut.joint_angle(dut.motor_position(0.7)) == pytest.approx(0.7)
    assert dut.motor_position(0.3) == 0.0
    assert dut.joint_angle(6.0) == pytest.approx(-1.0 + 0.3)
    assert dut.joint_rate(-12.0) == pytest.approx(2.0)
    # joint torque = direction * gear * motor torque.
    assert dut.joint_torque(0.5) == pytest.approx(-3.0)
    command = decode_command(dut.torque_command(3.0), drive.ranges)
    assert command.torque_Nm == pytest.approx(-0.5, abs=_step(-18, 18, 12))
    assert command.kp_Nm_per_rad == 0.0 and command.kd_Nms_per_rad == 0.0
    # Clamped to the joint's maximum (the drive could give 6 * 18 N·m).
    assert decode_command(dut.torque_command(40.0), drive.ranges).torque_Nm == pytest.approx(
        -5.0 / 6.0, abs=_step(-18, 18, 12)
    )
    assert dut.torque_limits_Nm == (-5.0, 5.0)


@pytest.fixture(scope="module")
def dbc():
    return cantools.database.load_file(str(DBC))


def test_dbc_describes_every_frame(dbc):
    config = CanHardware()
    frames = {m.frame_id: m for m in dbc.messages}
    for drive in config.drives:
        message = frames[drive.drive_id]
        assert message.length == 8 and message.name == f"{drive.joint}_command"
    assert frames[config.host_id].length == 6
    assert frames[config.boom.frame_id].length == 8
    assert dbc.get_message_by_name("drive_reply").get_signal_by_name("drive_id").choices[3] == "k_l"


def test_code_and_dbc_agree(dbc):
    rng = np.random.default_rng(7)
    names = {
        "position_rad": "position",
        "velocity_rad_per_s": "velocity",
        "kp_Nm_per_rad": "kp",
        "kd_Nms_per_rad": "kd",
        "torque_Nm": "torque",
    }
    for _ in range(300):
        values = {f: rng.uniform(*span) for f, span, _ in COMMAND_FIELDS}
        data = encode_command(MitCommand(**values), RANGES)
        ours = decode_command(data, RANGES)
        theirs = dbc.decode_message(3, data)
        for field, signal in names.items():
            assert theirs[signal] == pytest.approx(getattr(ours, field), abs=1e-9)
        assert dbc.encode_message(3, {names[f]: getattr(ours, f) for f in names}) == data

        reply = MitReply(
            int(rng.integers(1, 5)),
            values["position_rad"],
            values["velocity_rad_per_s"],
            values["torque_Nm"],
        )
        data = encode_reply(reply, RANGES)
        ours = decode_reply(data, RANGES)
        theirs = dbc.decode_message(0, data, decode_choices=False)
        assert theirs["drive_id"] == ours.drive_id
        assert theirs["position"] == pytest.approx(ours.position_rad, abs=1e-9)
        assert theirs["velocity"] == pytest.approx(ours.velocity_rad_per_s, abs=1e-9)
        assert theirs["torque"] == pytest.approx(ours.torque_Nm, abs=1e-9)

        data = encode_boom(BoomPose(rng.uniform(-20, 20), rng.uniform(0, 3), rng.uniform(-3, 3)))
        ours = decode_boom(data)
        theirs = dbc.decode_message(0x0B0, data)
        assert theirs["hip_travel"] == pytest.approx(ours.hip_travel_m, abs=1e-9)
        assert theirs["hip_height"] == pytest.approx(ours.hip_height_m, abs=1e-9)
        assert theirs["torso_pitch"] == pytest.approx(ours.torso_pitch_rad, abs=1e-9)


def test_frame_bits_match_the_notes():
    assert frame_bits(8) == (111, 135)
    assert frame_bits(6) == (95, 115)


def test_four_drives_on_one_bus_at_1kHz_are_above_the_ceiling():
    config = CanHardware()
    (load,) = bus_loads(config, 1000.0)
    # 4 x (111 + 95) bits per ms of the drives, plus the boom's 111.
    assert load.nominal == pytest.approx((4 * 206 + 111) / 1000)
    assert load.worst_case == pytest.approx((4 * 250 + 135) / 1000)
    assert overloaded(config, [load]) == [load]


def test_two_buses_of_two_drives_fit():
    config = CanHardware(buses=[CanBus(drives=["h_l", "k_l"]), CanBus(drives=["h_r", "k_r"])])
    loads = bus_loads(config, 1000.0)
    assert [round(100 * x.nominal, 1) for x in loads] == [52.3, 41.2]
    assert [round(100 * x.worst_case, 1) for x in loads] == [63.5, 50.0]
    assert overloaded(config, loads) == []
    assert [round(100 * x.nominal, 1) for x in bus_loads(CanHardware(), 500.0)] == [52.3]


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda c: setattr(c.drives[1], "drive_id", 1), "station.drives"),
        (lambda c: setattr(c.drives[2], "drive_id", 0), "station.drives[2].drive_id"),
        (lambda c: setattr(c.drives[0], "direction", 2), "station.drives[0].direction"),
        (
            lambda c: setattr(c.drives[3], "limits_rad", [1.0, -1.0]),
            "station.drives[3].limits_rad",
        ),
        (lambda c: c.buses.append(CanBus(drives=["h_l"])), "station.buses"),
        (lambda c: setattr(c.boom, "bus", 3), "station.boom.bus"),
        (lambda c: setattr(c, "capture_file", "run.txt"), "station.capture_file"),
        (
            lambda c: setattr(c.watchdog, "reply_deadline_s", 1e-3),
            "station.watchdog.reply_deadline_s",
        ),
        (
            lambda c: setattr(c.watchdog, "max_command_ratio", 0.5),
            "station.watchdog.max_command_ratio",
        ),
        (
            lambda c: setattr(c.emulator, "faults", [CorruptBytes(first_byte=2)]),
            "station.emulator.faults[0].first_byte",
        ),
        (
            lambda c: setattr(c.scheduling, "fifo_priority", 100),
            "station.scheduling.fifo_priority",
        ),
        (
            lambda c: setattr(c.emulator.scheduling, "cpus", [0, 64]),
            "station.emulator.scheduling.cpus",
        ),
    ],
)
def test_inconsistent_configurations_name_their_field(change, field):
    config = CanHardware()
    change(config)
    with pytest.raises(ScenarioError, match=re.escape(f"field '{field}'")):
        check_hardware(config, period_s=1e-3)


def test_a_reply_deadline_must_fit_the_wall_clock_period():
    config = CanHardware()
    config.watchdog.reply_deadline_s = 1e-3
    with pytest.raises(ScenarioError, match="1 ms is not shorter than the control period"):
        check_hardware(config, period_s=1e-3)
    check_hardware(config, period_s=2e-3)
    config.realtime_rate = 0.0  # lockstep: no wall-clock period to fit
    config.watchdog.reply_deadline_s = 0.05
    check_hardware(config, period_s=1e-3)
