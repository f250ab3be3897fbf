"""Hardware in the loop on python-can's virtual bus, against the emulator.

The unchanged walking diagram on the CAN hardware branch walks like the
direct simulation; every injected fault ends in the safe stop with its
reason, in bounded time, each drive's last frame being "exit motor mode".
"""

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from saurian_drake.cli import main
from saurian_drake.experiments.walk import WalkMonitor, walk
from saurian_drake.model.drives import MitCommand
from saurian_drake.systems.emulator.plant import EmulatedDrive
from saurian_drake.systems.emulator.robot import CanRobotEmulator
from saurian_drake.systems.hardware.config import (
    JOINTS,
    BusOff,
    CorruptBytes,
    DelayReplies,
    DoubleReplies,
    DropReplies,
    ErrorFrame,
    FreezeBoom,
    PositionOutOfRange,
    StopBoom,
    StopDrive,
    WrongId,
    drive_of,
)
from saurian_drake.systems.hardware.protocol import EXIT_MOTOR_MODE, decode_boom
from saurian_drake.systems.hardware.station import hardware_session
from saurian_drake.systems.scenario import load_scenario, standing_hip_height_m
from tests.test_hardware_protocol import DBC
from tests.test_scenario import DIAGRAMS

HIL = DIAGRAMS / "hil_virtual_can.yaml"
STEPS = 10


def hil_scenario(*faults):
    """The HIL scenario on buses of unique names, with the emulator's faults."""
    scenario = load_scenario(HIL)
    tag = uuid.uuid4().hex[:8]
    for bus in scenario.hardware.buses:
        bus.channel = f"{bus.channel}-{tag}"
    scenario.hardware.emulator.faults = list(faults)
    return scenario


def step_lengths(result) -> np.ndarray:
    """The step length of every exchange, read where the latched record changes."""
    records = result.logs["last_step"]
    changed = np.flatnonzero(np.diff(records[:, 0]) != 0) + 1
    return records[changed, 3]


def run_hil(scenario, capture_dir, steps=STEPS):
    with CanRobotEmulator(scenario) as emulator:
        with hardware_session(capture_dir) as session:
            # Paced, in real time, by the interface's own schedule.
            result = walk(scenario=scenario, steps=steps)
    return result, session, emulator


def sent_by_host(capture):
    """The frames the host sent, per drive id, from a bus capture."""
    frames = {}
    for msg in can.LogReader(str(capture)):
        if not msg.is_rx and not msg.is_error_frame:
            frames.setdefault(msg.arbitration_id, []).append(bytes(msg.data))
    return frames


def assert_safe_stop_was_last(scenario, emulator, capture):
    sent = sent_by_host(capture)
    for joint in JOINTS:
        assert emulator.last_received[joint] == EXIT_MOTOR_MODE, joint
        assert sent[drive_of(scenario.hardware, joint).drive_id][-1] == EXIT_MOTOR_MODE, joint


@pytest.fixture(scope="module")
def direct():
    return walk(scenario=load_scenario(HIL).simulated(), steps=STEPS)


def test_hil_walks_like_the_direct_simulation(direct, tmp_path, capsys):
    scenario = hil_scenario()
    start = time.monotonic()
    hil, session, emulator = run_hil(scenario, tmp_path)
    wall = time.monotonic() - start
    assert session.fault is None
    assert not hil.metrics["fell"], hil.metrics["fall_reason"]
    assert hil.metrics["steps"] >= STEPS
    speed = hil.metrics["mean_speed_mps"], direct.metrics["mean_speed_mps"]
    step = step_lengths(hil).mean(), step_lengths(direct).mean()
    with capsys.disabled():
        print(
            f"\nHIL over virtual CAN: {hil.metrics['steps']} steps, speed {speed[0]:.4f} "
            f"vs {speed[1]:.4f} m/s direct, step {step[0]:.4f} vs {step[1]:.4f} m, "
            f"{wall:.1f} s wall"
        )
    assert speed[0] == pytest.approx(speed[1], rel=0.10)
    assert step[0] == pytest.approx(step[1], rel=0.10)
    assert wall < 120

    # The capture: every frame decodes with the DBC; one command per drive per tick.
    capture = tmp_path / scenario.hardware.capture_file
    assert_safe_stop_was_last(scenario, emulator, capture)
    dbc = cantools.database.load_file(str(DBC))
    records = list(can.LogReader(str(capture)))
    for msg in records:
        if not (msg.arbitration_id in (1, 2, 3, 4) and msg.data[:7] == b"\xff" * 7):
            dbc.decode_message(msg.arbitration_id, msg.data)
    ticks = len(hil.logs["t"])
    commands = sent_by_host(capture)[drive_of(scenario.hardware, "k_r").drive_id]
    # The logs end at the last step's tick; the walk's monitor ends the run
    # up to one of its periods later.
    late = round(WalkMonitor.PERIOD_S / scenario.controller.period_s)
    assert ticks <= len(commands) <= ticks + 4 + late


# (fault, reason, longest emulated time from the fault's start to the stop, s).
# Silences and ages count in wall-clock time: in lockstep a silent drive
# costs one 50 ms reply deadline; a drive that does not answer cannot confirm
# "exit motor mode" either, and is named as still in motor mode.
FAULTS = [
    (
        StopDrive(joint="k_l", start_s=0.3),
        r"^drive k_l \(id 3, bus 0\): no reply for 5\d\.\d ms \(timeout 5 ms\); "
        r"still in motor mode: k_l \(no answer after it from k_l within 20 ms\)$",
        0.002,
    ),
    (DropReplies(share=0.6, start_s=0.3), r"^drive .*: no reply for 5\d\.\d ms", 0.05),
    (
        DelayReplies(joint="h_r", delay_s=0.5, start_s=0.3),
        r"^drive h_r \(id 2, bus 1\): no reply for 5\d\.\d ms .*still in motor mode: h_r",
        0.002,
    ),
    (CorruptBytes(joint="k_l", start_s=0.3), r"^drive k_l .*: implausible reply", 0.003),
    (
        CorruptBytes(joint="k_l", start_s=0.3, first_byte=3),
        r"^drive k_l .*: implausible reply, (rate|torque) ",
        0.01,
    ),
    (
        WrongId(joint="k_r", answer_id=9, start_s=0.3),
        r"^reply from unknown drive id 9 on bus 1",
        0.002,
    ),
    (
        PositionOutOfRange(joint="k_l", drift_rad_per_s=20.0, start_s=0.3),
        # The drifting reading, or a knee the controller drove past its limit
        # or faster than any plausible rate while it chased that reading.
        r"^drive k_[lr] .*: (position -?\d\.\d+ rad beyond its limits \[-0\.1, 2\.4\] rad"
        r"|implausible reply, rate)",
        0.2,
    ),
    (StopBoom(start_s=0.3), r"^boom node: no frame for 1\d\.\d ms", 0.1),
    (FreezeBoom(start_s=0.3), r"^boom node: frozen, the same frame for 1\d\.\d ms", 0.1),
    (ErrorFrame(bus=1, start_s=0.3), r"^bus 1 \(virtual:saurian_right-\w+\): error frame", 0.002),
    (BusOff(bus=0, start_s=0.3), r"^bus 0 \(virtual:saurian_left-\w+\): bus-off", 0.002),
]


@pytest.mark.parametrize(
    "fault, reason, within_s",
    FAULTS,
    ids=[f"{type(f[0]).__name__}{i}" for i, f in enumerate(FAULTS)],
)
def test_every_fault_ends_in_the_safe_stop(fault, reason, within_s, tmp_path):
    scenario = hil_scenario(fault)
    start = time.monotonic()
    result, session, emulator = run_hil(scenario, tmp_path)
    assert time.monotonic() - start < 30
    assert session.fault is not None and re.search(reason, session.fault), session.fault
    # The emulator's clock leads the host's by the period it has just stepped.
    period = scenario.controller.period_s
    assert fault.start_s - period - 1e-9 <= result.logs["t"][-1] <= fault.start_s + within_s
    assert_safe_stop_was_last(scenario, emulator, tmp_path / scenario.hardware.capture_file)


def test_a_drive_answering_late_every_tick_is_a_fault_that_names_it(tmp_path):
    """Replies 15 ms late against a 10 ms deadline: each lands in the next
    tick's window, where it would pass for that tick's reply; paired with its
    own command, it is late, and the fourth in a row stops the run. (In
    lockstep every reply waits for the plant's step: a deadline of a few ms
    would make a loaded machine's drives all late.)"""
    scenario = hil_scenario(DelayReplies(joint="k_r", delay_s=0.015, start_s=0.3))
    watchdog = scenario.hardware.watchdog
    watchdog.reply_deadline_s = 0.01
    # Silences and ages count in wall time: each tick now takes 10 ms or more.
    watchdog.reply_timeout_s = watchdog.boom_timeout_s = 0.1
    result, session, emulator = run_hil(scenario, tmp_path)
    assert re.fullmatch(
        r"drive k_r \(id 4, bus 1\): answers late, 4 replies in a row after their tick's "
        r"10 ms reply deadline \(at most 3; the last \d+\.\d ms after it\).*",
        session.fault,
    ), session.fault
    # Three ticks of late replies pass; the fourth stops (a tick or two of
    # silence before the first late reply lands).
    period = scenario.controller.period_s
    assert 0.3 <= result.logs["t"][-1] <= 0.3 + 7 * period + 1e-9
    assert_safe_stop_was_last(scenario, emulator, tmp_path / scenario.hardware.capture_file)


def test_a_drive_answering_twice_is_a_fault_that_names_it(tmp_path):
    scenario = hil_scenario(DoubleReplies(joint="h_l", start_s=0.3))
    result, session, emulator = run_hil(scenario, tmp_path)
    assert session.fault == (
        "drive h_l (id 1, bus 0): answers twice, 4 commands in a row answered more than "
        "once (at most 3)"
    )
    period = scenario.controller.period_s
    assert 0.3 - period <= result.logs["t"][-1] <= 0.3 + 5 * period + 1e-9
    assert_safe_stop_was_last(scenario, emulator, tmp_path / scenario.hardware.capture_file)


def test_a_drive_missing_at_the_start_fails_it_with_its_name(tmp_path):
    scenario = hil_scenario(StopDrive(joint="h_r", start_s=0.0))
    scenario.hardware.watchdog.startup_timeout_s = 0.2
    with pytest.raises(RuntimeError, match=r"drive h_r \(id 2, bus 1 virtual:saurian_right-"):
        run_hil(scenario, tmp_path)
    assert sent_by_host(tmp_path / scenario.hardware.capture_file)[2][-1] == EXIT_MOTOR_MODE


def test_the_command_line_runs_over_virtual_can(tmp_path, capsys):
    assert main(["hardware", str(HIL), "--dry-run"]) == 0
    plan = capsys.readouterr().out
    assert "bus 0 virtual:saurian_left at 1000 kbit/s: h_l (id 1), k_l (id 3), boom node" in plan
    assert "load 52.3 % nominal, 63.5 % worst case" in plan
    assert "bus 1 virtual:saurian_right" in plan and "41.2 % nominal" in plan
    assert "nothing sent" in plan

    output = tmp_path / "run"
    output.mkdir()
    (output / "reaction_forces.png").write_bytes(b"a simulated walk's, before")
    assert main(["hardware", str(HIL), "--emulate", "--steps", "2", "--output", str(output)]) == 0
    summary = capsys.readouterr().out
    assert "2 steps over CAN (emulated)" in summary and "stopped cleanly" in summary
    assert "(lockstep)" in summary
    for name in ("metrics.json", "log.npz", "can.log", "tick_times.png", "tick_times.npz"):
        assert (output / name).is_file()
    # The plots draw what the hardware measures: no foot forces.
    assert (output / "tracking_and_torques.png").is_file()
    assert not (output / "reaction_forces.png").exists()
    hardware = json.loads((output / "metrics.json").read_text())["hardware"]
    timing = hardware["timing"]
    assert timing["mode"] == "lockstep" and timing["ticks"] > 100
    assert 0 < timing["tick_us"]["median"] <= timing["tick_us"]["p99"] <= timing["tick_us"]["max"]
    assert hardware["stop"]["reason"] is None and hardware["stop"]["not_confirmed"] == []


@pytest.mark.parametrize(
    "arguments, error",
    [
        (
            [str(HIL), "--steps", "0"],
            "saurian hardware: error: argument --steps: must be a whole number > 0, got '0' "
            "(see saurian hardware --help)",
        ),
        (
            [str(DIAGRAMS / "walk.yaml"), "--emulate"],
            f"saurian hardware: error: {DIAGRAMS / 'walk.yaml'}: the station is !Simulated; a "
            "run on hardware needs `station: !CanHardware {...}` with the robot's buses, drives "
            "and watchdog (see diagrams/hil_virtual_can.yaml)",
        ),
    ],
    ids=["steps 0", "a simulated station"],
)
def test_the_command_line_refuses_bad_input_in_one_line(arguments, error, capsys):
    assert main(["hardware", *arguments]) == 2
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [error] and captured.out == ""


@pytest.mark.parametrize("command", ["hardware", "emulate"])
def test_an_interface_python_can_does_not_know_is_refused_in_one_line(command, tmp_path, capsys):
    scenario = tmp_path / "nonsense.yaml"
    scenario.write_text(HIL.read_text().replace("interface: virtual", "interface: nonsense", 1))
    arguments = ["--dry-run"] if command == "hardware" else ["--duration", "0.1"]
    assert main([command, str(scenario), *arguments, "--output", str(tmp_path / "out")]) == 2
    captured = capsys.readouterr()
    assert re.fullmatch(
        rf"saurian {command}: error: {re.escape(str(scenario))}: field "
        r"'station\.buses\[0\]\.interface': 'nonsense' is not an interface python-can knows "
        r"\(one of [a-z0-9_, ]*socketcan[a-z0-9_, ]*virtual\)\n",
        captured.err,
    ), captured.err
    assert captured.out == ""


def _no_port_scenario(tmp_path):
    """The HIL scenario whose second bus is a serial port that does not exist."""
    pytest.importorskip("serial")
    scenario = tmp_path / "no_port.yaml"
    scenario.write_text(
        HIL.read_text().replace(
            "interface: virtual\n    channel: saurian_right",
            "interface: serial\n    channel: /dev/saurian-no-such-port",
        )
    )
    return scenario


def test_the_emulator_on_a_bus_that_cannot_be_opened_says_which_in_one_line(tmp_path, capsys):
    """The second bus is a serial port that does not exist: the emulator
    closes the first and names the second."""
    scenario = _no_port_scenario(tmp_path)
    arguments = ["emulate", str(scenario), "--duration", "0.1", "--output", str(tmp_path)]
    assert main(arguments) == 2
    captured = capsys.readouterr()
    assert re.fullmatch(
        rf"saurian emulate: error: {re.escape(str(scenario))}: field 'station\.buses\[1\]': "
        r"serial:/dev/saurian-no-such-port cannot be opened: .*No such file or directory.*\n",
        captured.err,
    ), captured.err


def test_the_host_on_a_bus_that_cannot_be_opened_says_which_in_one_line(tmp_path, capsys):
    """`saurian hardware` whose second bus is a serial port that does not
    exist: nothing is sent, one line names the file and the field, exit 2."""
    scenario = _no_port_scenario(tmp_path)
    arguments = ["hardware", str(scenario), "--steps", "1", "--output", str(tmp_path / "run")]
    assert main(arguments) == 2
    captured = capsys.readouterr()
    assert re.fullmatch(
        rf"saurian hardware: error: {re.escape(str(scenario))}: field 'station\.buses\[1\]': "
        r"serial:/dev/saurian-no-such-port cannot be opened: .*No such file or directory.*\n",
        captured.err.splitlines(keepends=True)[-1],
    ), captured.err
    assert "safe stop" not in captured.err


def test_a_fall_on_hardware_is_a_safe_stop_that_says_so(tmp_path, capsys):
    """The fall limit just below the standing hip height, above the walking
    hip's (the legs are bent): a fall at the first check."""
    scenario = tmp_path / "fall.yaml"
    limit_m = standing_hip_height_m() - 1e-4
    scenario.write_text(HIL.read_text() + f"fall:\n  min_hip_height_m: {limit_m}\n")
    output = tmp_path / "run"
    assert main(["hardware", str(scenario), "--emulate", "--output", str(output)]) == 1
    captured = capsys.readouterr()
    assert "stopped cleanly" not in captured.out
    assert re.search(
        r"safe stop: fall: hip 0\.\d+ m above the ground, below the limit", captured.out
    )
    assert re.fullmatch(
        r"saurian hardware: safe stop: fall: hip 0\.\d+ m above the ground, below the limit\n",
        captured.err,
    )
    stop = json.loads((output / "metrics.json").read_text())["hardware"]["stop"]
    assert stop["reason"].startswith("fall: ") and stop["not_confirmed"] == []
    sent = sent_by_host(output / "can.log")
    assert all(sent[drive_id][-1] == EXIT_MOTOR_MODE for drive_id in (1, 2, 3, 4))


def test_a_fall_stops_every_drive_within_20_ms_of_the_boom_frame_showing_it(tmp_path):
    """The torso pitches past 0.3 rad at about 70 ms of the walk; every frame
    is read on the virtual buses by a third end of each (timestamps: the
    senders' time.time()). After the boom frame showing the fall the host
    sends each drive its stop (zero torque, exit motor mode) and nothing else."""
    scenario = hil_scenario()
    scenario.fall.max_torso_pitch_rad = 0.3
    sniffers = [can.Bus(interface="virtual", channel=b.channel) for b in scenario.hardware.buses]
    try:
        result, session, emulator = run_hil(scenario, tmp_path)
        frames = [
            (msg, i)
            for i, bus in enumerate(sniffers)
            for msg in iter(lambda b=bus: b.recv(0), None)
        ]
    finally:
        for bus in sniffers:
            bus.shutdown()
    assert re.fullmatch(r"fall: torso pitch 0\.3\d rad beyond the limit", session.fault)
    assert result.metrics["fell"] and result.metrics["fall_reason"] == session.fault[6:]
    frames.sort(key=lambda f: f[0].timestamp)
    boom = scenario.hardware.boom.frame_id
    fall_at = next(
        msg.timestamp
        for msg, i in frames
        if i == 0
        and msg.arbitration_id == boom
        and abs(decode_boom(msg.data).torso_pitch_rad) > 0.3
    )
    after = [
        (msg.arbitration_id, bytes(msg.data), msg.timestamp)
        for msg, _ in frames
        if msg.timestamp > fall_at and msg.arbitration_id in (1, 2, 3, 4)
    ]
    for drive_id in (1, 2, 3, 4):
        sent = [data for i, data, _ in after if i == drive_id]
        assert len(sent) == 2 and sent[1] == EXIT_MOTOR_MODE, (drive_id, sent)
    last_exit_ms = (max(t for _, data, t in after if data == EXIT_MOTOR_MODE) - fall_at) * 1e3
    print(f"\nfall: last exit frame {last_exit_ms:.1f} ms after the boom frame showing it")
    assert last_exit_ms <= 20


def test_sigterm_ends_the_command_in_the_safe_stop_with_143(tmp_path):
    """The command in a process of its own, walking in lockstep; SIGTERM once
    its capture shows it walking (4,300 frames)."""
    output = tmp_path / "run"
    command = [sys.executable, "-m", "saurian_drake.cli", "hardware", str(HIL), "--emulate"]
    process = subprocess.Popen(
        [*command, "--steps", "50", "--output", str(output)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)},
    )
    capture = output / "can.log"
    part = output / "can.log.part"  # the frames as they come, 23 bytes each
    deadline = time.monotonic() + 120
    while not (part.is_file() and part.stat().st_size > 100_000):
        assert process.poll() is None and time.monotonic() < deadline, process.communicate()
        time.sleep(0.05)
    process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 143, (out, err)
    assert err.splitlines()[-1] == "saurian hardware: safe stop: terminated by SIGTERM"
    sent = sent_by_host(capture)
    assert all(sent[drive_id][-1] == EXIT_MOTOR_MODE for drive_id in (1, 2, 3, 4))


def test_the_real_time_plan_says_where_the_threads_run(capsys):
    assert main(["hardware", str(HIL.parent / "hil_realtime.yaml"), "--dry-run"]) == 0
    plan = capsys.readouterr().out
    assert "loop thread: SCHED_FIFO 50 scheduling, CPUs [0], polling when idle" in plan
    assert "emulator thread: SCHED_FIFO 50 scheduling, CPUs [1]" in plan
    assert main(["hardware", str(HIL), "--dry-run"]) == 0  # lockstep: no schedule to keep
    assert "thread:" not in capsys.readouterr().out


def test_a_failed_emulated_plant_is_reported(tmp_path, capsys, caplog, monkeypatch):
    """The free-running emulator's plant fails (its contact solver gave up,
    here at its 100th step): it stops, the host's watchdog stops the run on
    the silent boom node, and the run says why the plant stopped."""
    real, steps = CanRobotEmulator._advance, [0]

    def advance(self, torques):
        steps[0] += 1
        if steps[0] == 100:
            raise RuntimeError("the contact solver did not converge\n(details)")
        real(self, torques)

    monkeypatch.setattr(CanRobotEmulator, "_advance", advance)
    scenario = tmp_path / "free.yaml"
    scenario.write_text(
        HIL.read_text()
        .replace("realtime_rate: 0.0", "realtime_rate: 0.25")
        .replace("reply_deadline_s: 0.05", "reply_deadline_s: 0.003")
        .replace("reply_timeout_s: 0.005", "reply_timeout_s: 0.5")
        # A busy machine's late ticks are not this test's subject.
        .replace(
            "boom_timeout_s: 0.01",
            "boom_timeout_s: 0.05\n    max_lateness_s: 1.0\n    max_missed_ticks: 1000000",
        )
    )
    output = tmp_path / "run"
    assert main(["hardware", str(scenario), "--emulate", "--output", str(output)]) == 1
    assert "safe stop: boom node: no frame" in capsys.readouterr().err
    metrics = json.loads((output / "metrics.json").read_text())["hardware"]
    assert metrics["emulator_plant_failure"] == "the contact solver did not converge"
    assert "the emulated plant had stopped: the contact solver did not converge" in caplog.text


def physical_over_can():
    """diagrams/physical.yaml (backlashed, compliant drives with their own
    rate loop, kd 5 N·m·s/rad) on the HIL scenario's CAN station."""
    station = hil_scenario().station
    return dataclasses.replace(load_scenario(DIAGRAMS / "physical.yaml"), station=station)


def test_the_physical_robot_through_the_emulator_walks_like_the_direct_walk(tmp_path):
    """In lockstep: the same plant, the same first ticks (until the CAN
    branch's boom rates, difference quotients through a low-pass filter,
    part the controllers), and a walk of the same speed and steps. The drives'
    rate loop (the commands' kd) acts once: the emulated plant's own."""
    scenario = physical_over_can()
    steps = 4
    direct = walk(scenario=scenario.simulated(), steps=steps)
    emulated, session, _ = run_hil(scenario, tmp_path, steps=steps)
    assert session.fault is None and not emulated.metrics["fell"]
    for key in ("torques", "joints", "joint_rates"):
        np.testing.assert_allclose(emulated.logs[key][:3], direct.logs[key][:3], atol=1e-12)
    for name in ("mean_speed_mps", "mean_step_length_m"):
        assert emulated.metrics[name] == pytest.approx(direct.metrics[name], rel=0.05), name


def test_an_emulated_drive_leaves_its_rate_loop_to_a_plant_that_models_it():
    """The plant of physical.yaml applies kd·(q̇ at the tick - q̇ of the motor)
    at every plant step; the drive's MIT law then adds only its torque, at
    any rate (free running its state has moved on since the host measured)."""
    scenario = physical_over_can()
    config = scenario.hardware
    drive = EmulatedDrive("k_l", config, rate_loop_in_plant=True)
    bare = EmulatedDrive("k_l", config)
    command = MitCommand(velocity_rad_per_s=1.0, kd_Nms_per_rad=5.0, torque_Nm=0.5)
    for d in (drive, bare):
        d.motor_mode, d.command = True, command
    assert drive.motor_torque(0.0, 0.2) == pytest.approx(0.5)
    assert bare.motor_torque(0.0, 0.2) == pytest.approx(0.5 + 5.0 * 0.8)
    with CanRobotEmulator(scenario) as emulator:
        assert all(d.rate_loop_in_plant for d in emulator._drives.values())
