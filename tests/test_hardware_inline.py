"""Inline buses: emulated drives that answer in the host's thread, and the
emulator's plant in a process of its own behind shared memory."""

import re
import select
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import can
import numpy as np
import pytest

from saurian_drake.cli import main
from saurian_drake.errors import ScenarioError
from saurian_drake.experiments.hardware_run import capture_periods as _capture_periods
from saurian_drake.experiments.realtime_bench import realtime_scenario
from saurian_drake.experiments.walk import walk
from saurian_drake.systems.emulator import plant as emulated_plant
from saurian_drake.systems.emulator.robot import CanRobotEmulator
from saurian_drake.systems.hardware import inline, scheduling
from saurian_drake.systems.hardware.config import (
    JOINTS,
    DelayReplies,
    ErrorFrame,
    StopBoom,
    StopDrive,
    check_hardware,
    drive_of,
)
from saurian_drake.systems.hardware.protocol import JointScale
from saurian_drake.systems.hardware.transport import CanTransport
from saurian_drake.systems.scenario import load_scenario
from tests.test_hardware_hil import assert_safe_stop_was_last, hil_scenario, run_hil
from tests.test_scenario import DIAGRAMS

inline.register()


def on_inline_buses(scenario):
    """The scenario's buses made inline buses of unique names."""
    tag = uuid.uuid4().hex[:8]
    for i, bus in enumerate(scenario.hardware.buses):
        bus.interface, bus.channel = inline.INTERFACE, f"{i}-{tag}"
    return scenario


def test_an_inline_bus_answers_in_the_senders_thread():
    """The robot's end answers each host frame in the sending thread, so the
    answer is readable (its descriptor ready) when the send returns; with no
    robot's end a frame is lost; an end is opened once per channel."""
    channel = f"unit-{uuid.uuid4().hex[:8]}"
    host = can.Bus(interface=inline.INTERFACE, channel=channel)
    try:
        host.send(can.Message(arbitration_id=1, data=b"\x01", is_extended_id=False))  # lost
        assert host.recv(timeout=0.0) is None
        robot = can.Bus(interface=inline.INTERFACE, channel=channel, node="robot")
        answered_in = []

        def answer(msg):
            answered_in.append(threading.get_ident())
            robot.send(can.Message(arbitration_id=0, data=msg.data[::-1], is_extended_id=False))

        robot.answer = answer
        host.send(can.Message(arbitration_id=1, data=b"\x01\x02", is_extended_id=False))
        assert answered_in == [threading.get_ident()]
        assert select.select([host.fileno()], [], [], 0.0)[0] == [host.fileno()]
        reply = host.recv(timeout=0.0)
        assert bytes(reply.data) == b"\x02\x01" and host.recv(timeout=0.0) is None
        with pytest.raises(can.CanInitializationError, match="its robot end is open already"):
            can.Bus(interface=inline.INTERFACE, channel=channel, node="robot")
        robot.shutdown()
        host.send(can.Message(arbitration_id=1, data=b"\x03", is_extended_id=False))  # lost
        assert host.recv(timeout=0.0) is None
    finally:
        host.shutdown()


def test_the_plants_state_is_never_read_half_written():
    """The plant publishes into the slot its next number names, then the
    number: a reader gets the newest whole state even while the next one is
    being written (it never waits for the writer); a read of the host's
    commands while it writes gives up (None) instead of waiting."""
    block = np.zeros(emulated_plant._SIZE)
    size = emulated_plant._STATE
    first, second = np.arange(size, dtype=float), -np.arange(size, dtype=float)
    emulated_plant._publish(block, first)
    assert np.array_equal(emulated_plant._newest(block), first)
    number = block[emulated_plant._PUBLISHED] + 1  # the writer, stopped half-way
    start = emulated_plant._SLOTS + int(number % 2) * size
    block[start : start + size // 2] = second[: size // 2]
    assert np.array_equal(emulated_plant._newest(block), first)
    emulated_plant._publish(block, second)
    assert np.array_equal(emulated_plant._newest(block), second)
    assert emulated_plant._read(block) is not None
    block[emulated_plant._COMMAND_SEQ] += 1  # the host, stopped half-way
    assert emulated_plant._read(block) is None


def test_inline_lockstep_walks_as_the_virtual_buses_do(tmp_path):
    """In lockstep the same emulator answers the same frames: two steps over
    inline buses (the plant stepped in the host's thread) log what they log
    over virtual buses (the emulator's own thread), value for value."""
    virtual, session, by_thread = run_hil(hil_scenario(), tmp_path / "virtual", steps=2)
    assert session.fault is None
    result, session, emulator = run_hil(on_inline_buses(hil_scenario()), tmp_path / "inline", 2)
    assert session.fault is None and result.metrics["steps"] == 2
    for name in ("joints", "joint_rates", "torques", "hip_xz", "q_T"):
        assert np.array_equal(result.logs[name], virtual.logs[name]), name
    assert emulator.steps == by_thread.steps and emulator.frames_in == by_thread.frames_in


@pytest.mark.parametrize(
    "fault, reason",
    [
        (StopDrive(joint="k_l", start_s=0.3), r"^drive k_l \(id 3, bus 0\): no reply for"),
        (DelayReplies(joint="h_r", delay_s=0.5, start_s=0.3), r"^drive h_r .*: no reply for"),
        (StopBoom(start_s=0.3), r"^boom node: no frame for 1\d\.\d ms"),
        (ErrorFrame(bus=1, start_s=0.3), r"^bus 1 \(saurian_inline:1-\w+\): error frame"),
    ],
    ids=["StopDrive", "DelayReplies", "StopBoom", "ErrorFrame"],
)
def test_inline_faults_end_in_the_safe_stop(fault, reason, tmp_path):
    scenario = on_inline_buses(hil_scenario(fault))
    result, session, emulator = run_hil(scenario, tmp_path)
    assert session.fault is not None
    assert re.search(reason, session.fault), session.fault
    assert fault.start_s - 2e-3 <= result.logs["t"][-1] <= fault.start_s + 0.1
    assert_safe_stop_was_last(scenario, emulator, tmp_path / scenario.hardware.capture_file)


def test_the_plant_process_steps_on_its_own_clock():
    """Free running on inline buses: the replies are there when the sends
    return (an exchange whose deadline has passed already has all four);
    once released, the plant steps in its process on its own wall clock,
    never faster than the slot, whether the host sends or not; the boom
    node broadcasts on its own schedule."""
    scenario, x0 = realtime_scenario(scale=4.0)
    on_inline_buses(scenario)
    config = scenario.hardware
    slot = scenario.controller.period_s / config.realtime_rate
    zero = {j: JointScale(drive_of(config, j)).torque_command(0.0) for j in JOINTS}
    with CanRobotEmulator(scenario, initial_state=x0) as dut:
        with CanTransport(config) as host:
            host.start()
            assert dut.steps == 0
            received = host.exchange(zero, deadline=time.monotonic())
            assert len(received.replies) == 4 and not received.errors
            began = time.monotonic()
            time.sleep(0.4)
            received = host.exchange(zero, deadline=time.monotonic())
            elapsed, stepped, plant_time = time.monotonic() - began, dut.steps, dut.time_s
    assert len(received.replies) == 4 and received.boom is not None
    assert 0.25 * elapsed / slot < stepped <= elapsed / slot + 2
    assert dut.plant_failure is None and plant_time == pytest.approx(stepped * 1e-3)


def test_inline_buses_need_the_emulator_of_this_process(tmp_path, capsys):
    realtime = DIAGRAMS / "hil_realtime.yaml"
    assert main(["hardware", str(realtime), "--output", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "field 'station.buses[0].interface': saurian_inline reaches only the emulator" in err
    assert main(["emulate", str(realtime), "--duration", "0.1"]) == 2
    assert "joins the host and the emulator inside one process" in capsys.readouterr().err


def test_poll_idle_keeps_the_loops_cpus_polling_then_restores_them(fake_cpu_sysfs):
    """The CPU's PM QoS resume latency is "n/a" (no idle state but polling)
    while placed, and as it was after; a CPU the kernel does not show is a
    refusal, returned for a warning."""
    latency = fake_cpu_sysfs / "cpu0" / "power" / "pm_qos_resume_latency_us"
    latency.write_text("25\n")
    before, refused = scheduling.place(0, [0], poll_idle=True)
    try:
        assert refused == [] and latency.read_text() == "n/a"
    finally:
        scheduling.restore(before)
    assert latency.read_text() == "25"
    (fake_cpu_sysfs / "cpu0" / "power" / "pm_qos_resume_latency_us").unlink()
    before, refused = scheduling.place(0, [0], poll_idle=True)
    scheduling.restore(before)
    assert len(refused) == 1 and refused[0].startswith("polling when idle on CPU 0")


@pytest.mark.parametrize(
    "where, field",
    [("scheduling", "station.scheduling.poll_idle"), ("emulator", "station.emulator.scheduling")],
)
def test_poll_idle_is_the_loops_own_and_names_its_cpus(where, field):
    config = load_scenario(DIAGRAMS / "hil_realtime.yaml").hardware
    if where == "scheduling":
        config.scheduling.cpus = []
    else:
        config.emulator.scheduling.poll_idle = True
    with pytest.raises(ScenarioError, match=f"field '{field}"):
        check_hardware(config, period_s=1e-3)


def test_the_shipped_real_time_scenario_is_inline_with_a_polling_loop():
    config = load_scenario(DIAGRAMS / "hil_realtime.yaml").hardware
    assert {bus.interface for bus in config.buses} == {inline.INTERFACE}
    assert config.scheduling.poll_idle and config.scheduling.cpus == [0]
    assert config.emulator.scheduling.cpus == [1] and not config.emulator.scheduling.poll_idle


def test_the_command_period_is_read_from_the_captures_timestamps(tmp_path):
    """Each joint's intervals between the torque commands the host sent, on
    its bus: the drives' answers, special frames and other buses' frames do
    not count."""
    capture = tmp_path / "can.log"
    command, special = "0" * 16, "FF" * 7 + "FC"
    capture.write_text(
        f"(100.000000) can0 001#{special} T\n"
        f"(100.001000) can0 001#{command} T\n"
        f"(100.001200) can0 000#01{'0' * 10} R\n"
        f"(100.002000) can0 001#{command} T\n"
        f"(100.002100) can1 001#{command} T\n"
        f"(100.004000) can0 001#{command} T\n"
        f"(100.004100) can0 001#{'FF' * 7}FD T\n"
    )
    scenario = load_scenario(DIAGRAMS / "hil_realtime.yaml")
    scenario.hardware.drives[0].drive_id = 1  # h_l, on bus 0 ("0": candump's can0)
    periods = _capture_periods(capture, scenario)
    assert periods["h_l"]["median"] == pytest.approx(1500.0)
    assert periods["h_l"]["max"] == pytest.approx(2000.0)
    assert periods["k_l"] == {"median": None, "p99": None, "max": None}


@pytest.fixture(scope="module")
def delayed_walks():
    """hil_realtime.yaml's walk simulated with the real drives' delay (a
    period of sensing on the simulated station's one: two periods, which the
    CAN station's sampled GPI is designed for), and with a period more than
    that design (a busy machine's late reply at every tick), 6 steps each."""
    results = {}
    for case, periods in (("designed", 1), ("a period more", 2)):
        scenario = load_scenario(DIAGRAMS / "hil_realtime.yaml").simulated()
        scenario.plant.actuators.sensing.delay_periods = periods
        scenario.controller.loop_delay_s = 2 * scenario.controller.period_s
        results[case] = walk(scenario=scenario, steps=6).metrics
    return results


def test_the_real_time_controller_has_margin_for_the_loops_delay(delayed_walks):
    """The paper's roots on the drives' delay: well inside the torque limit
    and the friction cone; with a period more than designed it still walks."""
    designed, late = delayed_walks["designed"], delayed_walks["a period more"]
    assert not designed["fell"] and designed["steps"] == 6
    assert designed["max_abs_torque_Nm"] < 4.9 and designed["max_friction_ratio"] < 0.5
    assert not late["fell"] and late["steps"] == 6


HOST_SCRIPT = """
import sys, time
from saurian_drake.systems.emulator.plant import PlantProcess
from saurian_drake.systems.scenario import load_scenario
if __name__ == "__main__":
    with PlantProcess(load_scenario(sys.argv[1])) as plant:
        print(plant._serving._process.pid, flush=True)
        time.sleep(60)
"""


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "State:\\tZ" not in state  # a zombie has ended


def test_a_host_killed_outright_leaves_no_plant_behind(tmp_path):
    script = tmp_path / "host.py"
    script.write_text(HOST_SCRIPT)
    host = subprocess.Popen(
        [sys.executable, str(script), str(DIAGRAMS / "hil_realtime.yaml")],
        stdout=subprocess.PIPE,
        text=True,
    )
    plant = int(host.stdout.readline())
    assert _running(plant)
    host.kill()
    host.wait()
    deadline = time.monotonic() + 5.0
    while _running(plant) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _running(plant)
