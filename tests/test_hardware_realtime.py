"""The hardware loop in real time, against the free-running emulator.

The station runs on its wall-clock schedule (1 kHz) under a joint PD made of
Drake's compiled primitives (a few µs a tick), over loopback buses, against
the emulator in a process of its own stepping its plant on its own wall
clock (diagrams/hil_realtime.yaml): the schedule and the watchdog are
measured without the walking controller's cost. For each fault, the time
from the moment it acted to the last "exit motor mode" a drive received is
measured by the wall clock and must be at most 20 ms (the README's table
prints these).
"""

import os
import re
import signal
import threading
import time
import uuid

import can
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    MatrixGain,
    Sine,
    TrajectorySource,
)
from pydrake.trajectories import PiecewisePolynomial

from saurian_drake.hardware.config import (
    JOINTS,
    BusOff,
    CorruptBytes,
    DelayReplies,
    DropReplies,
    ErrorFrame,
    FreezeBoom,
    PositionOutOfRange,
    StopBoom,
    StopDrive,
    WrongId,
    drive_of,
)
from saurian_drake.hardware.emulator import CanRobotEmulator, EmulatorProcess
from saurian_drake.hardware.loopback import LoopbackBus
from saurian_drake.hardware.protocol import EXIT_MOTOR_MODE, JointScale
from saurian_drake.hardware.station import MakeCanHardwareStation, hardware_session
from saurian_drake.hardware.transport import CanTransport
from saurian_drake.scenario import load_scenario
from saurian_drake.simulate import initial_state
from tests.test_hardware_interface import free_udp_ports
from tests.test_scenario import DIAGRAMS

REALTIME = DIAGRAMS / "hil_realtime.yaml"
# The posture held, and the hips' sway about it (rad, Hz): the joints move,
# so a frozen boom node can be told from a robot standing still.
POSTURE = np.array([-0.3, 0.3, 0.1, 0.1])
SWAY_RAD, SWAY_HZ = 0.1, 2.0
KP, KD = 15.0, 0.5
# Above this load average (one minute) something else holds the machine's
# two cores, and a 1 kHz loop of two processes cannot keep its slots.
MAX_LOAD = 1.5


# How long to wait for the machine to quieten (the suite runs these tests
# first, see tests/conftest.py, so in CI this wait is short).
QUIET_WAIT_S = 120.0


@pytest.fixture(scope="module", autouse=True)
def idle_machine():
    """Real-time figures mean something only on an idle machine: this waits
    for one, and skips (on a developer's busy machine) only if none comes."""
    deadline = time.monotonic() + QUIET_WAIT_S
    while os.getloadavg()[0] > MAX_LOAD and time.monotonic() < deadline:
        time.sleep(2.0)
    load = os.getloadavg()[0]
    if load > MAX_LOAD:
        pytest.skip(f"load average {load:.2f} > {MAX_LOAD} for {QUIET_WAIT_S:.0f} s")


def realtime_scenario(*faults, armed=("reply_timeout_s", "boom_timeout_s")):
    """hil_realtime.yaml standing, on free ports, with the emulator's faults.

    Only the rules under test are the real robot's: the loop-overrun rule,
    and of the silence and age timeouts those not `armed`, are loosened
    (to a second and to 50 ms), so that on a shared machine the loop's own
    hiccups cannot end a run before the fault it measures (the overrun rule
    is test_hardware_safety's)."""
    scenario = load_scenario(REALTIME)
    watchdog = scenario.hardware.watchdog
    watchdog.max_missed_ticks = 1_000_000
    watchdog.max_lateness_s = 1.0
    for name in {"reply_timeout_s", "boom_timeout_s"} - set(armed):
        setattr(watchdog, name, 0.05)
    first = free_udp_ports(2 * len(scenario.hardware.buses))
    for i, bus in enumerate(scenario.hardware.buses):
        bus.channel = str(first + 2 * i)
    scenario.initial.joints_rad = list(POSTURE)
    scenario.hardware.emulator.faults = list(faults)
    return scenario


def held_station(scenario, kick=None):
    """The CAN station under u = KP (q_d(t) - q) - KD q̇, q_d swaying the hips,
    plus the torques of the trajectory `kick`, if any."""
    builder = DiagramBuilder()
    station = builder.AddSystem(MakeCanHardwareStation(scenario))
    gain = np.zeros((4, 14))
    gain[:, 3:7] = -KP * np.eye(4)
    gain[:, 10:14] = -KD * np.eye(4)
    feedback = builder.AddSystem(MatrixGain(gain))
    posture = builder.AddSystem(ConstantVectorSource(KP * POSTURE))
    sway = builder.AddSystem(
        Sine(
            KP * SWAY_RAD * np.array([1.0, -1.0, 0.0, 0.0]),
            2 * np.pi * SWAY_HZ * np.ones(4),
            np.zeros(4),
        )
    )
    torques = builder.AddSystem(Adder(3 if kick is None else 4, 4))
    builder.Connect(station.GetOutputPort("measured_state"), feedback.get_input_port())
    builder.Connect(feedback.get_output_port(), torques.get_input_port(0))
    builder.Connect(posture.get_output_port(), torques.get_input_port(1))
    builder.Connect(sway.get_output_port(0), torques.get_input_port(2))
    if kick is not None:
        source = builder.AddSystem(TrajectorySource(kick))
        builder.Connect(source.get_output_port(), torques.get_input_port(3))
    builder.Connect(torques.get_output_port(), station.GetInputPort("actuation"))
    return builder.Build()


def run_held(scenario, duration_s):
    """(status message, session, emulator) of a held run in real time."""
    with EmulatorProcess(scenario, initial_state=initial_state(scenario)) as emulator:
        with hardware_session() as session:
            simulator = Simulator(held_station(scenario))
            simulator.Initialize()
            status = simulator.AdvanceTo(duration_s)
    return status.message(), session, emulator


def test_the_free_running_emulator_keeps_its_own_clock():
    """Once every drive has had a torque command, the plant steps at 1 kHz of
    wall time whether the host sends or not, and the boom node broadcasts
    (in this process, on virtual buses)."""
    scenario = realtime_scenario()
    tag = uuid.uuid4().hex[:8]
    for bus in scenario.hardware.buses:
        bus.interface, bus.channel = "virtual", f"free-{bus.channel}-{tag}"
    config = scenario.hardware
    zero = {j: JointScale(drive_of(config, j)).torque_command(0.0) for j in JOINTS}
    with CanRobotEmulator(scenario, initial_state=initial_state(scenario)) as dut:
        with CanTransport(config) as host:
            host.start()
            assert dut.steps == 0  # held until the first command set
            host.exchange(zero)
            began, steps = time.monotonic(), dut.steps
            time.sleep(0.3)
            elapsed, stepped = time.monotonic() - began, dut.steps - steps
            booms = host.exchange(zero).boom
    assert stepped == pytest.approx(elapsed / 1e-3, rel=0.1)
    assert booms is not None


def test_the_loop_keeps_its_wall_clock_schedule(capsys):
    """Two seconds held at 1 kHz: late ticks do not add up (absolute
    schedule), so most ticks start on their slots and the median command
    period is the period; how often a tick overran its slot is printed."""
    message, session, _ = run_held(realtime_scenario(armed=NEITHER), 2.0)
    assert message == "" and session.fault is None, message
    timing = session.interfaces[0].timing.summary()
    lateness_s = session.interfaces[0].timing.arrays()["lateness_s"]
    with capsys.disabled():
        print(
            f"\nheld station in real time: {timing['ticks']} ticks, command period median "
            f"{timing['command_period_us']['median']:.0f} µs, p99 "
            f"{timing['command_period_us']['p99']:.0f} µs; tick median "
            f"{timing['tick_us']['median']:.0f} µs, {timing['deadline_misses']} misses, worst "
            f"lateness {timing['worst_lateness_us']:.0f} µs"
        )
    assert timing["ticks"] == pytest.approx(2000, abs=2)
    assert np.median(lateness_s) < 0.2e-3  # most ticks start on their slot
    assert timing["command_period_us"]["median"] == pytest.approx(1000, rel=0.05)


# (fault, reason); each starts at 0.05 s of emulated time. How long a
# silence lasted when it was judged depends on the machine's load (5-9 ms);
# the bound that matters is the test's: the last exit frame within 20 ms. The timeouts armed
# for each: SILENCE, AGE, or NEITHER.
SILENCE, AGE, NEITHER = ("reply_timeout_s",), ("boom_timeout_s",), ()
FAULTS = [
    (StopDrive(joint="k_l", start_s=0.05), r"^drive k_l \(id 3, bus 0\): no reply for \d+\.\d ms"),
    (DropReplies(joint="h_r", share=1.0, start_s=0.05), r"^drive h_r .*: no reply for \d+\.\d ms"),
    (DelayReplies(joint="h_r", delay_s=0.5, start_s=0.05), r"^drive h_r .*: no reply for \d+\.\d"),
    (CorruptBytes(joint="k_l", start_s=0.05), r"^drive k_l .*: implausible reply"),
    (
        CorruptBytes(joint="k_l", start_s=0.05, first_byte=3),
        r"^drive k_l .*: implausible reply, (rate|torque) ",
    ),
    # A drive that answers with another id cannot confirm its exit either.
    (
        WrongId(joint="k_r", answer_id=9, start_s=0.05),
        r"^reply from unknown drive id 9 on bus 1; still in motor mode: k_r",
    ),
    (
        PositionOutOfRange(joint="k_l", drift_rad_per_s=10.0, start_s=0.05),
        r"^drive k_l .*: position 2\.4\d* rad beyond its limits",
    ),
    (StopBoom(start_s=0.05), r"^boom node: no frame for 1\d\.\d ms"),
    (FreezeBoom(start_s=0.05), r"^boom node: frozen, the same frame for 1\d\.\d ms"),
    (ErrorFrame(bus=1, start_s=0.05), r"^bus 1 \(saurian_loopback:\d+\): error frame"),
    (BusOff(bus=0, start_s=0.05), r"^bus 0 \(saurian_loopback:\d+\): bus-off"),
]
FAULT_IDS = [
    "StopDrive",
    "DropReplies",
    "DelayReplies",
    "CorruptBytes",
    "CorruptBytes rate/torque",
    "WrongId",
    "PositionOutOfRange",
    "StopBoom",
    "FreezeBoom",
    "ErrorFrame",
    "BusOff",
]


@pytest.mark.parametrize("fault, reason", FAULTS, ids=FAULT_IDS)
def test_every_fault_stops_within_20_ms_in_real_time(fault, reason, capsys, request):
    armed = {StopDrive: SILENCE, DropReplies: SILENCE, DelayReplies: SILENCE}.get(
        type(fault), AGE if isinstance(fault, (StopBoom, FreezeBoom)) else NEITHER
    )
    scenario = realtime_scenario(fault, armed=armed)
    if isinstance(fault, PositionOutOfRange):  # the PD answers the drift with more
        scenario.hardware.watchdog.max_command_ratio = 10.0  # than the 2 × 5 N·m bound
    message, session, emulator = run_held(scenario, 0.5)
    assert re.search(reason, session.fault), session.fault
    assert message == f"safe stop: {session.fault.split('; still in motor mode')[0]}"
    for joint in JOINTS:
        assert emulator.last_received[joint] == EXIT_MOTOR_MODE, joint
    stop_ms = 1e3 * (max(emulator.exit_received_at.values()) - emulator.fault_time)
    with capsys.disabled():
        print(f"\n{request.node.callspec.id}: fault to last exit frame {stop_ms:.1f} ms")
    assert 0 < stop_ms <= 20.0


def _stall(monkeypatch, n, action):
    """Runs action() right after the host's n-th exchange; returns when it ran."""
    real = CanTransport.exchange
    calls = {"n": 0}
    at = {}

    def exchange(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == n:
            at["t"] = time.time()
            action()
        return real(self, *args, **kwargs)

    monkeypatch.setattr(CanTransport, "exchange", exchange)
    return at


def _sigterm():
    os.kill(os.getpid(), signal.SIGTERM)


BURSTS: list[threading.Thread] = []


def _ctrl_c_burst():
    """20 SIGINTs over 2 ms, from another thread: most land during the stop."""

    def burst():
        for _ in range(20):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1e-4)

    BURSTS.append(threading.Thread(target=burst))
    BURSTS[-1].start()


@pytest.fixture
def absorb_late_interrupts():
    """SIGINTs after the session's end are counted here, not pytest's."""
    late = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: late.append(signum))
    yield late
    while BURSTS:
        BURSTS.pop().join()
    signal.signal(signal.SIGINT, previous)


def _transmit_buffer_full(monkeypatch):
    """Every host send refused for 15 ms (the emulator is another process)."""
    real_send = LoopbackBus.send
    until = time.monotonic() + 0.015

    def send(self, msg, timeout=None):
        if time.monotonic() < until:
            raise can.CanOperationError("Transmit buffer full")
        return real_send(self, msg, timeout)

    monkeypatch.setattr(LoopbackBus, "send", send)


HOST_FAULTS = {
    "SIGTERM": (lambda mp: _sigterm(), r"^terminated by SIGTERM$"),
    "Ctrl-C burst": (lambda mp: _ctrl_c_burst(), r"^interrupted \(SIGINT\)$"),
    "loop stall 8 ms": (lambda mp: time.sleep(0.008), r"^loop overrun: the tick at t = "),
    "transmit buffer full 15 ms": (
        _transmit_buffer_full,
        r"^bus \d \(saurian_loopback:\d+\): send failed: Transmit buffer full$",
    ),
}


@pytest.mark.parametrize("name", list(HOST_FAULTS))
def test_host_faults_stop_within_20_ms_in_real_time(
    name, monkeypatch, capsys, absorb_late_interrupts
):
    """At the 100th tick: a signal, a stall of the loop, a full transmit buffer."""
    inject, reason = HOST_FAULTS[name]
    at = _stall(monkeypatch, 100, lambda: inject(monkeypatch))
    scenario = realtime_scenario(armed=NEITHER)
    if name.startswith("loop stall"):  # the rule under test
        scenario.hardware.watchdog.max_lateness_s = 5e-3
    with EmulatorProcess(scenario, initial_state=initial_state(scenario)) as emulator:
        try:
            with hardware_session() as session:
                simulator = Simulator(held_station(scenario))
                simulator.Initialize()
                simulator.AdvanceTo(0.5)
        except KeyboardInterrupt:
            pass
    assert re.search(reason, session.fault), session.fault
    for joint in JOINTS:
        assert emulator.last_received[joint] == EXIT_MOTOR_MODE, joint
    stop_ms = 1e3 * (max(emulator.exit_received_at.values()) - at["t"])
    with capsys.disabled():
        print(f"\n{name}: fault to last exit frame {stop_ms:.1f} ms")
    assert 0 < stop_ms <= 20.0


def test_a_controller_fault_stops_within_20_ms_in_real_time(capsys):
    """The PD's torque command jumps to 1e6 N·m at 0.1 s."""
    scenario = realtime_scenario(armed=NEITHER)
    kick = np.zeros((4, 3))
    kick[0, 1:] = 1e6
    kick = PiecewisePolynomial.ZeroOrderHold([0.0, 0.1, 10.0], kick)
    with EmulatorProcess(scenario, initial_state=initial_state(scenario)) as emulator:
        with hardware_session() as session:
            simulator = Simulator(held_station(scenario, kick=kick))
            simulator.Initialize()
            status = simulator.AdvanceTo(0.5)
    assert "controller fault: torque command h_l = 1e+06 N·m" in status.message()
    # Found in the tick that computed it: from the stop's start.
    began = session.transports[0].stop_record.began_at
    stop_ms = 1e3 * (max(emulator.exit_received_at.values()) - began)
    with capsys.disabled():
        print(f"\ncontroller fault: detection to last exit frame {stop_ms:.1f} ms")
    assert 0 < stop_ms <= 20.0
