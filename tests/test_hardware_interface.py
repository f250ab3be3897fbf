"""The transport and the CanHardwareInterface on python-can's virtual bus.

The far end is a scripted robot (fixed readings, no plant), so each layer is
tested alone; the emulator and the walking diagram are test_hardware_hil's.
"""

import threading
import time
import uuid

import can
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from saurian_drake.systems.emulator.robot import EmulatorProcess
from saurian_drake.systems.hardware.config import JOINTS, CanBus, CanHardware, bus_of, drive_of
from saurian_drake.systems.hardware.loopback import free_udp_ports
from saurian_drake.systems.hardware.protocol import (
    ENTER_MOTOR_MODE,
    EXIT_MOTOR_MODE,
    BoomPose,
    JointScale,
    MitReply,
    decode_command,
    encode_boom,
    encode_reply,
    special_frame,
)
from saurian_drake.systems.hardware.station import MakeCanHardwareStation, hardware_session
from saurian_drake.systems.hardware.transport import CanFault, CanTransport
from saurian_drake.systems.scenario import Scenario
from saurian_drake.systems.station import MakeSaurianStation

JOINT_ANGLES = {"h_l": -0.3, "h_r": -0.1, "k_l": 0.4, "k_r": 0.6}
JOINT_RATES = {"h_l": 1.0, "h_r": -2.0, "k_l": 0.5, "k_r": 3.0}
POSE = BoomPose(0.25, 0.42, 0.18)


def virtual_config(**changes) -> CanHardware:
    """Two virtual buses of unique names; k_r mounted reversed through a gear."""
    tag = uuid.uuid4().hex[:8]
    config = CanHardware(
        buses=[
            CanBus(interface="virtual", channel=f"left-{tag}", drives=["h_l", "k_l"]),
            CanBus(interface="virtual", channel=f"right-{tag}", drives=["h_r", "k_r"]),
        ],
        realtime_rate=0.0,
    )
    k_r = drive_of(config, "k_r")
    k_r.direction, k_r.gear_ratio, k_r.zero_offset_rad = -1, 2.0, 0.1
    config.watchdog.reply_deadline_s = 0.02
    config.watchdog.startup_timeout_s = 0.2
    for name, value in changes.items():
        setattr(config, name, value)
    return config


def scenario_with(config: CanHardware) -> Scenario:
    return Scenario(station=config)


class ScriptedRobot(can.Listener):
    """Drives with scripted joint readings, and a boom node.

    A special frame is answered at once, after a boom frame ("exit motor
    mode" not by the drives in `deaf_to_exit`).
    Like the lockstep emulator, once every drive has a torque command it
    answers them all, the boom node's frame first (on a bus with drives, so
    the host has it once their replies are in); with `moving` the joints
    then advance one millisecond at their rates. `on_tick(robot, n)`, if
    set, runs before the n-th set of answers (counting from 1) and may
    return False to send none.
    """

    def __init__(self, config: CanHardware, *, silent=()):
        self._config = config
        self.silent = set(silent)
        self.deaf_to_exit = set()
        self.moving = False
        self.on_tick = None
        self.angles = dict(JOINT_ANGLES)
        self.rates = dict(JOINT_RATES)
        self.torques = {j: 0.0 for j in JOINTS}
        self.ticks = 0
        self._scales = {j: JointScale(drive_of(config, j)) for j in JOINTS}
        self._ids = {drive_of(config, j).drive_id: j for j in JOINTS}
        self._waiting = set(JOINTS)
        self._lock = threading.Lock()
        self.received = {j: [] for j in JOINTS}
        # time.time() of each frame received, per drive.
        self.received_at = {j: [] for j in JOINTS}
        self.buses = [can.Bus(interface="virtual", channel=b.channel) for b in config.buses]
        self._notifiers = [can.Notifier(bus, [self], timeout=0.05) for bus in self.buses]

    def on_message_received(self, msg):
        if msg.arbitration_id not in self._ids:
            return
        with self._lock:
            joint = self._ids[msg.arbitration_id]
            data = bytes(msg.data)
            self.received[joint].append(data)
            self.received_at[joint].append(time.time())
            if special_frame(data):
                self.send_boom(POSE)
                deaf = joint in self.deaf_to_exit and special_frame(data) == "exit"
                if not deaf and joint not in self.silent:
                    self._answer(joint)
                return
            self._waiting.discard(joint)
            if self._waiting:
                return
            self._waiting = set(JOINTS)
            self.ticks += 1
            if self.on_tick is not None and self.on_tick(self, self.ticks) is False:
                return
            self.send_boom(POSE)
            if self.moving:
                for j in JOINTS:
                    self.angles[j] += 1e-3 * self.rates[j]
            for j in JOINTS:
                if j not in self.silent:
                    self._answer(j)

    def send(self, bus: int, **frame):
        self.buses[bus].send(can.Message(is_extended_id=False, **frame))

    def send_boom(self, pose: BoomPose):
        self.send(self._config.boom.bus, arbitration_id=0x0B0, data=encode_boom(pose))

    def _answer(self, joint):
        scale = self._scales[joint]
        reply = MitReply(
            scale.drive.drive_id,
            scale.motor_position(self.angles[joint]),
            scale.motor_velocity(self.rates[joint]),
            scale.motor_torque(self.torques[joint]),
        )
        data = encode_reply(reply, scale.drive.ranges)
        self.send(bus_of(self._config, joint), arbitration_id=0, data=data)

    def commands(self, joint):
        """The torque commands a drive received (special frames left out)."""
        ranges = self._scales[joint].drive.ranges
        return [decode_command(d, ranges) for d in self.received[joint] if not special_frame(d)]

    def last_exit_at(self) -> float:
        """When the last drive got its last "exit motor mode" (time.time())."""
        return max(
            at
            for j in JOINTS
            for at, data in zip(self.received_at[j], self.received[j])
            if data == EXIT_MOTOR_MODE
        )

    def close(self):
        for notifier in self._notifiers:
            notifier.stop(timeout=0.2)
        for bus in self.buses:
            bus.shutdown()


def _last_frames_are_the_safe_stop(robot, config):
    for joint in JOINTS:
        frames = robot.received[joint]
        assert frames[-1] == EXIT_MOTOR_MODE, joint
        assert frames[-2] == JointScale(drive_of(config, joint)).torque_command(0.0), joint


def test_both_branches_have_the_contract_ports(config):
    scenario = scenario_with(config)
    simulated = MakeSaurianStation(scenario.simulated())
    dut = MakeSaurianStation(scenario)  # built, nothing opened
    assert simulated.HasSubsystemNamed("plant")
    assert dut.HasSubsystemNamed("can_hardware_interface")
    assert dut.num_input_ports() == 1 and dut.num_output_ports() == 1
    assert dut.GetInputPort("actuation").size() == 4
    assert dut.GetOutputPort("measured_state").size() == 14


def test_transport_starts_then_sends_all_and_collects(config, robot):
    with CanTransport(config) as dut:
        start = dut.start()
        assert sorted(msg.data[0] for _, _, msg in start.replies) == [1, 2, 3, 4]
        assert start.boom is not None
        commands = {j: JointScale(drive_of(config, j)).torque_command(0.5) for j in JOINTS}
        for _ in range(3):
            received = dut.exchange(commands)
            assert sorted((bus, msg.data[0]) for bus, _, msg in received.replies) == [
                (0, 1),
                (0, 3),
                (1, 2),
                (1, 4),
            ]
            assert received.boom.data == encode_boom(POSE) and not received.errors
    for joint in JOINTS:
        assert robot.received[joint][0] == ENTER_MOTOR_MODE
        assert len(robot.commands(joint)) == 3 + 1  # and the safe stop's zero torque
    _last_frames_are_the_safe_stop(robot, config)


def test_leaving_the_transport_by_an_exception_is_a_safe_stop(config, robot):
    with pytest.raises(ValueError, match="lost"):
        with CanTransport(config) as dut:
            dut.start()
            raise ValueError("lost")
    assert dut.fault == "ValueError: lost" and not dut.is_open
    _last_frames_are_the_safe_stop(robot, config)


def test_the_safe_stop_is_idempotent(config, robot):
    with CanTransport(config) as dut:
        dut.start()
        dut.safe_stop("first")
        sent = {j: len(robot.received[j]) for j in JOINTS}
        dut.safe_stop("second")
        with pytest.raises(CanFault, match="stopped"):
            dut.exchange({})
    time.sleep(0.05)
    assert {j: len(robot.received[j]) for j in JOINTS} == sent
    assert dut.fault == "first"
    _last_frames_are_the_safe_stop(robot, config)


def test_a_silent_drive_fails_the_start_with_its_name(config):
    robot = ScriptedRobot(config, silent={"k_r"})
    try:
        start = time.monotonic()
        with CanTransport(config) as dut:
            with pytest.raises(CanFault, match=r"drive k_r \(id 4, bus 1 virtual:right-"):
                dut.start()
        assert time.monotonic() - start < 1.0
    finally:
        robot.close()
    _last_frames_are_the_safe_stop(robot, config)


def _run(config, actuation, duration_s=0.02, capture_dir=None):
    """The hardware station under constant torques; (status message, measured)."""
    with hardware_session(capture_dir) as session:
        station = MakeCanHardwareStation(scenario_with(config))
        simulator = Simulator(station)
        context = simulator.get_mutable_context()
        station.GetInputPort("actuation").FixValue(context, np.asarray(actuation, float))
        simulator.Initialize()
        status = simulator.AdvanceTo(duration_s)
        measured = station.GetOutputPort("measured_state").Eval(context).copy()
    return status.message(), measured, session


def test_interface_measures_in_station_order_and_clamps(config, robot):
    message, measured, session = _run(config, [1.0, -2.0, 9.0, 3.0])
    assert message == "" and session.fault is None
    np.testing.assert_allclose(
        measured[:3], [POSE.hip_travel_m, POSE.hip_height_m, POSE.torso_pitch_rad], atol=1e-4
    )
    np.testing.assert_allclose(measured[3:7], [JOINT_ANGLES[j] for j in JOINTS], atol=1e-3)
    np.testing.assert_allclose(measured[7:10], 0.0, atol=1e-9)  # the boom stands still
    np.testing.assert_allclose(measured[10:], [JOINT_RATES[j] for j in JOINTS], atol=0.02)
    # Motor torques: k_l clamped to 5 N·m; k_r reversed through its 2:1 gear.
    sent = {j: robot.commands(j)[0] for j in JOINTS}
    assert sent["h_l"].torque_Nm == pytest.approx(1.0, abs=0.005)
    assert sent["k_l"].torque_Nm == pytest.approx(5.0, abs=0.005)
    assert sent["k_r"].torque_Nm == pytest.approx(-1.5, abs=0.005)
    assert all(c.kp_Nm_per_rad == 0 and c.kd_Nms_per_rad == 0 for c in sent.values())
    assert len(robot.commands("h_l")) == 20 + 1  # ticks at 0, 1, ..., 19 ms, then the stop
    _last_frames_are_the_safe_stop(robot, config)


def test_a_non_finite_command_is_never_sent(config, robot, tmp_path):
    message, _, session = _run(config, [0.0, np.nan, 0.0, np.inf], capture_dir=tmp_path)
    assert "non-finite torque command (h_r = nan, k_r = inf), not sent" in message
    assert session.fault.startswith("non-finite")
    for joint in JOINTS:  # enter motor mode, then the safe stop only
        assert [special_frame(d) for d in robot.received[joint]] == ["enter", None, "exit"]
    _last_frames_are_the_safe_stop(robot, config)
    records = list(can.LogReader(str(tmp_path / config.capture_file)))
    assert sum(not r.is_rx for r in records) == 3 * 4


def test_a_send_refused_past_the_tick_deadline_ends_in_the_safe_stop(config, robot, monkeypatch):
    """A transmit buffer full for 30 ms from the 30th frame: longer than a tick's
    20 ms deadline (a fault), then free again within the stop's 20 ms."""
    real = can.interfaces.virtual.VirtualBus.send
    calls = {"n": 0, "full_until": None}

    def flaky(self, msg, timeout=None):
        if self not in robot.buses:  # the host's sends only
            calls["n"] += 1
            if calls["n"] == 30:
                calls["full_until"] = time.monotonic() + 0.03
            if calls["full_until"] and time.monotonic() < calls["full_until"]:
                raise can.CanOperationError("transmit buffer full")
        return real(self, msg, timeout)

    monkeypatch.setattr(can.interfaces.virtual.VirtualBus, "send", flaky)
    message, _, session = _run(config, np.zeros(4))
    assert "send failed: transmit buffer full" in message
    assert session.fault.startswith("bus ") and "send failed" in session.fault
    assert "still in motor mode" not in session.fault
    _last_frames_are_the_safe_stop(robot, config)


def test_a_reader_error_ends_in_the_safe_stop(config, robot, monkeypatch):
    real = can.interfaces.virtual.VirtualBus._recv_internal
    calls = {"n": 0}

    def broken(self, timeout):
        if "right" in str(self.channel_id) and self.queue.qsize():
            calls["n"] += 1
            if calls["n"] == 20:
                raise can.CanOperationError("receive overrun")
        return real(self, timeout)

    monkeypatch.setattr(can.interfaces.virtual.VirtualBus, "_recv_internal", broken)
    message, _, _ = _run(config, np.zeros(4), duration_s=0.5)
    assert "bus 1 (virtual:right-" in message and "receive overrun" in message
    _last_frames_are_the_safe_stop(robot, config)


def test_tick_over_the_virtual_bus(config, robot, capsys):
    """Benchmark: one tick (send 4, collect 4 and the boom) with instant replies."""
    with hardware_session() as session:
        station = MakeCanHardwareStation(scenario_with(config))
        simulator = Simulator(station)
        context = simulator.get_mutable_context()
        station.GetInputPort("actuation").FixValue(context, np.zeros(4))
        simulator.Initialize()
        ticks = []
        for k in range(1, 1501):
            start = time.perf_counter()
            simulator.AdvanceTo(k * 1e-3)
            ticks.append(time.perf_counter() - start)
    assert session.fault is None
    us = np.asarray(ticks[100:]) * 1e6
    median, p99 = np.median(us), np.percentile(us, 99)
    with capsys.disabled():
        print(
            f"\ntick over the virtual bus (scripted drives): median {median:.0f} µs, "
            f"p99 {p99:.0f} µs"
        )
    assert median < 5000


def test_loopback_buses_join_two_ends_on_127_0_0_1():
    """The host's and the robot's end of a loopback bus, in one process here."""
    port = free_udp_ports(2)
    host = can.Bus(interface="saurian_loopback", channel=str(port))
    robot = can.Bus(interface="saurian_loopback", channel=str(port), node="robot")
    try:
        host.send(can.Message(arbitration_id=3, data=b"\x01\x02", is_extended_id=False))
        got = robot.recv(timeout=1.0)
        assert (got.arbitration_id, bytes(got.data), got.is_error_frame) == (3, b"\x01\x02", False)
        robot.send(can.Message(is_error_frame=True, arbitration_id=0x40, data=bytes(8)))
        back = host.recv(timeout=1.0)
        assert back.is_error_frame and back.arbitration_id == 0x40
        assert host.recv(timeout=0.0) is None
        assert host.fileno() >= 0
    finally:
        host.shutdown()
        robot.shutdown()


def test_the_emulator_in_its_own_process_answers_over_loopback():
    """Lockstep, so that the exchange is deterministic; its summary comes back.
    The waits are long: a busy machine's process answers late, and the
    exchange and the stop end when every drive has answered."""
    config = virtual_config()
    watchdog = config.watchdog
    watchdog.reply_deadline_s, watchdog.startup_timeout_s, watchdog.stop_deadline_s = 1.0, 5.0, 1.0
    port = free_udp_ports(4)
    for i, bus in enumerate(config.buses):
        bus.interface, bus.channel = "saurian_loopback", str(port + 2 * i)
    with EmulatorProcess(scenario_with(config)) as dut:
        with CanTransport(config) as host:
            host.start()
            commands = {j: JointScale(drive_of(config, j)).torque_command(0.0) for j in JOINTS}
            received = host.exchange(commands)
    assert sorted((bus, msg.data[0]) for bus, _, msg in received.replies) == [
        (0, 1),
        (0, 3),
        (1, 2),
        (1, 4),
    ]
    assert dut.steps == 2  # the tick's command set and the stop's zero torque
    assert all(dut.last_received[j] == EXIT_MOTOR_MODE for j in JOINTS)
    assert set(dut.exit_received_at) == set(JOINTS)
