"""The safe stop on every fault path of issue 12, over python-can's virtual bus.

Each test injects one fault on which a fault-injection study found the stop
missing or partial, against the scripted drives of test_hardware_interface,
and checks that every drive ends out of motor mode (its last frames zero
torque, then "exit motor mode"), that the reason is named, and, where it
matters, how long the stop took by the wall clock.
"""

import logging
import os
import re
import signal
import threading
import time

import can
import can.interfaces.virtual
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from saurian_drake.systems.hardware import signals
from saurian_drake.systems.hardware.config import JOINTS, drive_of
from saurian_drake.systems.hardware.protocol import (
    CAN_ERR_BUSOFF,
    CAN_ERR_CRTL,
    JointScale,
    MitReply,
    encode_reply,
    special_frame,
)
from saurian_drake.systems.hardware.signals import (
    Interrupted,
    last_scope_signal,
    raise_on_signals,
    raised_signal,
)
from saurian_drake.systems.hardware.station import MakeCanHardwareStation, hardware_session
from saurian_drake.systems.hardware.transport import CanTransport
from tests.test_hardware_interface import _last_frames_are_the_safe_stop, _run, scenario_with

VirtualBus = can.interfaces.virtual.VirtualBus


def _zero_commands(config):
    return {j: JointScale(drive_of(config, j)).torque_command(0.0) for j in JOINTS}


def _on_host_exchange(monkeypatch, n, action):
    """Runs action() when the host starts its n-th exchange (the n-th tick)."""
    real = CanTransport.exchange
    calls = {"n": 0}

    def exchange(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == n:
            action()
        return real(self, *args, **kwargs)

    monkeypatch.setattr(CanTransport, "exchange", exchange)


def _run_in_session(config, actuation, duration_s=0.05):
    """Like _run, but the session is kept whatever the run raises: (session, error)."""
    holder = {}
    try:
        with hardware_session() as session:
            holder["session"] = session
            station = MakeCanHardwareStation(scenario_with(config))
            simulator = Simulator(station)
            context = simulator.get_mutable_context()
            station.GetInputPort("actuation").FixValue(context, np.asarray(actuation, float))
            simulator.Initialize()
            simulator.AdvanceTo(duration_s)
    except BaseException as e:  # what the test expects is asserted by the caller
        return holder["session"], e
    return holder["session"], None


@pytest.fixture
def fallback_signal_handlers():
    """SIGTERM and SIGHUP raise RuntimeError unless a session handles them:
    a missing handler fails the test instead of killing pytest."""

    def unhandled(signum, frame):
        raise RuntimeError(f"{signal.Signals(signum).name} reached no handler")

    previous = {s: signal.signal(s, unhandled) for s in (signal.SIGTERM, signal.SIGHUP)}
    yield
    for s, handler in previous.items():
        signal.signal(s, handler)


@pytest.mark.parametrize(
    "signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=["SIGINT", "SIGTERM", "SIGHUP"]
)
def test_a_signal_ends_the_run_like_ctrl_c(
    config, robot, monkeypatch, fallback_signal_handlers, signum
):
    _on_host_exchange(monkeypatch, 10, lambda: os.kill(os.getpid(), signum))
    session, error = _run_in_session(config, np.zeros(4))
    assert isinstance(error, KeyboardInterrupt), error
    assert error.signum == signum and error.exit_code == 128 + signum
    name = signal.Signals(signum).name
    expected = "interrupted (SIGINT)" if name == "SIGINT" else f"terminated by {name}"
    assert session.fault == expected
    assert len(robot.commands("h_l")) == 9 + 1  # nine ticks, then the stop's zero torque
    _last_frames_are_the_safe_stop(robot, config)


def test_a_burst_of_interrupts_cannot_cancel_the_stop(config, robot, monkeypatch):
    """Ctrl-C at the 10th tick, then 19 more: one at every frame the host sends
    and every record logged, as a burst of interrupts lands."""
    burst = {"left": 20, "on": False}

    def interrupt():
        if burst["left"] > 0:
            burst["left"] -= 1
            burst["on"] = True
            os.kill(os.getpid(), signal.SIGINT)

    real_send = VirtualBus.send

    def send(self, msg, timeout=None):
        result = real_send(self, msg, timeout)
        if burst["on"] and self not in robot.buses:
            interrupt()
        return result

    class Interrupting(logging.Handler):
        def emit(self, record):
            if burst["on"]:
                interrupt()

    monkeypatch.setattr(VirtualBus, "send", send)
    _on_host_exchange(monkeypatch, 10, interrupt)
    handler = Interrupting()
    logging.getLogger().addHandler(handler)
    try:
        session, error = _run_in_session(config, np.zeros(4))
    finally:
        logging.getLogger().removeHandler(handler)
    assert isinstance(error, KeyboardInterrupt), error
    assert burst["left"] <= 20 - 9  # the first, and one per stop frame at least
    _last_frames_are_the_safe_stop(robot, config)


def test_a_blocked_log_cannot_hold_up_the_loop_or_the_stop(config, robot):
    """stderr blocked (a paused terminal, a full pipe): every emit waits 2 s.

    k_r falls silent at the 10th tick; the stop must reach every drive
    within the tick's deadline and the stop's, not after the log."""
    release = threading.Event()

    class Blocked(logging.Handler):
        def emit(self, record):
            release.wait(2.0)

    silent_at = {}

    def fall_silent(robot, n):
        if n == 10:
            robot.silent.add("k_r")
            silent_at["t"] = time.time()

    robot.on_tick = fall_silent
    handler = Blocked()
    logging.getLogger().addHandler(handler)
    try:
        message, _, session = _run(config, np.zeros(4), duration_s=0.05)
    finally:
        logging.getLogger().removeHandler(handler)
        release.set()
    assert re.search(r"drive k_r \(id 4, bus 1\): no reply for \d+\.\d ms", message)
    # The tick's 20 ms reply deadline, then the stop.
    assert robot.last_exit_at() - silent_at["t"] < 0.1
    _last_frames_are_the_safe_stop(robot, config)


def test_a_full_disk_breaks_neither_the_loop_nor_the_stop(config, robot, tmp_path, caplog):
    """The capture's file on a full disk (its .part is /dev/full): the run and
    its stop go on, and the capture says why it is missing."""
    (tmp_path / f"{config.capture_file}.part").symlink_to("/dev/full")
    with caplog.at_level(logging.WARNING, logger="saurian_drake.systems.hardware.capture"):
        message, _, session = _run(config, np.zeros(4), duration_s=0.02, capture_dir=tmp_path)
    assert message == "" and session.fault is None
    assert len(robot.commands("h_l")) == 20 + 1
    _last_frames_are_the_safe_stop(robot, config)
    assert "No space left on device" in caplog.text and "frames lost" in caplog.text


def test_a_stalled_capture_writer_never_blocks_and_loses_nothing(tmp_path):
    """Its process stopped (SIGSTOP) while 100,000 frames (2.3 MB, 35 pipes
    full) are recorded: recording returns all the same; resumed, it writes
    every frame."""
    from saurian_drake.systems.hardware.capture import BusCapture

    capture = BusCapture(tmp_path / "run.log", ["a", "b"])
    os.kill(capture._process.pid, signal.SIGSTOP)
    frames = 100_000

    def record():
        for i in range(frames):
            capture.record_sent(i % 2, 0x100 + i % 7, bytes([i % 256] * 8))

    recorder = threading.Thread(target=record)
    try:
        recorder.start()
        recorder.join(timeout=60)
        assert not recorder.is_alive(), "recording blocked on a stalled writer"
        time.sleep(0.2)  # the hand-over thread is now blocked in its write
    finally:
        os.kill(capture._process.pid, signal.SIGCONT)
    capture.stop()
    assert capture.error is None and capture.lost == 0
    records = list(can.LogReader(str(tmp_path / "run.log")))
    assert len(records) == frames and not (tmp_path / "run.log.part").exists()
    assert [m.channel for m in records[:2]] == ["a", "b"]
    assert bytes(records[-1].data) == bytes([(frames - 1) % 256] * 8)


@pytest.mark.parametrize(
    "full_s, full_buses, unconfirmed",
    [(0.015, {0, 1}, None), (0.1, {1}, "h_r, k_r")],
    ids=["15 ms on both buses", "100 ms on bus 1"],
)
def test_stop_frames_are_retried_until_the_stop_deadline(
    config, robot, monkeypatch, full_s, full_buses, unconfirmed
):
    channels = {config.buses[i].channel for i in full_buses}
    full = {"until": 0.0}
    real_send = VirtualBus.send

    def send(self, msg, timeout=None):
        if self not in robot.buses and self.channel_id in channels:
            if time.monotonic() < full["until"]:
                raise can.CanOperationError("Transmit buffer full")
        return real_send(self, msg, timeout)

    monkeypatch.setattr(VirtualBus, "send", send)
    # A deadline with room for a busy machine, between the two buffers' 15 and 100 ms.
    config.watchdog.stop_deadline_s = 0.06
    with hardware_session() as session:
        dut = CanTransport(config)
        session.adopt(dut)
        dut.start()
        dut.exchange(_zero_commands(config))
        full["until"] = time.monotonic() + full_s
        began = time.time()
        dut.safe_stop("test")
        fault = session.fault
    if unconfirmed is None:
        assert fault == "test"
        _last_frames_are_the_safe_stop(robot, config)
        assert full_s < robot.last_exit_at() - began < config.watchdog.stop_deadline_s
    else:
        assert fault.startswith(f"test; still in motor mode: {unconfirmed} (exit frame not sent")
        for joint in ("h_r", "k_r"):  # nothing got through after the tick
            assert [special_frame(d) for d in robot.received[joint]] == ["enter", None]
        for joint in ("h_l", "k_l"):
            assert robot.received[joint][-1] == b"\xff" * 7 + b"\xfd"


def test_only_replies_after_the_exit_frame_confirm_it(config, robot):
    """h_r ignores "exit motor mode"; one of its replies is queued before the stop."""
    robot.deaf_to_exit = {"h_r"}
    robot.on_tick = lambda robot, n: n == 1  # answers the tick, not the stop's zero torque
    with hardware_session() as session:
        dut = CanTransport(config)
        session.adopt(dut)
        dut.start()
        dut.exchange(_zero_commands(config))
        robot._answer("h_r")  # stale: it answers nothing the stop sent
        time.sleep(0.01)
        dut.safe_stop("test")
        fault = session.fault
    assert fault.startswith("test; still in motor mode: h_r (no answer after it from h_r")
    _last_frames_are_the_safe_stop(robot, config)


def _unknown_drive_reply(robot):
    ranges = drive_of(robot._config, "h_r").ranges
    robot.send(1, arbitration_id=0, data=encode_reply(MitReply(9, 0.0, 0.0, 0.0), ranges))


@pytest.mark.parametrize(
    "inject, reason",
    [
        (
            lambda r: r.send(1, is_error_frame=True, arbitration_id=CAN_ERR_CRTL, data=bytes(8)),
            r"^bus 1 \(virtual:right-\w+\): error frame \(class 0x4",
        ),
        (
            lambda r: r.send(0, is_error_frame=True, arbitration_id=CAN_ERR_BUSOFF, data=bytes(8)),
            r"^bus 0 \(virtual:left-\w+\): bus-off",
        ),
        (_unknown_drive_reply, r"^reply from unknown drive id 9 on bus 1$"),
        (
            lambda r: r.send(0, arbitration_id=0x123, data=bytes(8)),
            r"^bus 0 \(virtual:left-\w+\): frame from unknown id 0x123$",
        ),
    ],
    ids=["error frame", "bus-off", "unknown drive id", "unknown frame id"],
)
def test_bus_errors_and_unknown_ids_end_the_wait_at_once(config, robot, inject, reason):
    """At the 3rd tick the drives stay silent and the fault comes instead;
    the reply deadline is 0.5 s."""
    config.watchdog.reply_deadline_s = 0.5

    def on_tick(robot, n):
        if n == 3:
            inject(robot)
            return False
        return True

    robot.on_tick = on_tick
    with CanTransport(config) as dut:
        dut.start()
        commands = _zero_commands(config)
        for _ in range(2):
            assert not dut.exchange(commands).errors
        began = time.monotonic()
        received = dut.exchange(commands)
        waited = time.monotonic() - began
    assert re.search(reason, received.errors[0]), received.errors
    assert waited < 0.05


@pytest.mark.parametrize(
    "field, value, reason",
    [
        ("rates", 23.0, r"drive h_l \(id 1, bus 0\): implausible reply, rate 2[23]\.\d\d rad/s "),
        ("torques", 9.0, r"drive h_l \(id 1, bus 0\): implausible reply, torque [89]\.\d\d N·m "),
    ],
    ids=["rate", "torque"],
)
def test_out_of_range_reply_rates_and_torques_are_faults(config, robot, field, value, reason):
    """From the 5th tick h_l reports 23 rad/s (beyond its 20) or 9 N·m (beyond 1.5 × 5)."""

    def on_tick(robot, n):
        if n == 5:
            getattr(robot, field)["h_l"] = value

    robot.on_tick = on_tick
    message, _, _ = _run(config, np.zeros(4))
    assert re.search(reason, message), message
    assert len(robot.commands("h_l")) == 5 + 1
    _last_frames_are_the_safe_stop(robot, config)


def test_a_frozen_boom_node_is_detected(config, robot):
    """Its frame never changes: no fault while the joints stand still, a fault
    once they move (by 1-3 mrad a tick) for longer than 10 ms of wall time."""
    message, _, session = _run(config, np.zeros(4), duration_s=0.1)
    assert message == "" and session.fault is None
    robot.moving = True
    message, _, _ = _run(config, np.zeros(4), duration_s=1.0)
    assert re.search(
        r"boom node: frozen, the same frame for 1\d\.\d ms while the joints moved 0\.\d+ rad",
        message,
    ), message
    _last_frames_are_the_safe_stop(robot, config)


def test_a_command_beyond_twice_the_limit_is_a_controller_fault(config, robot):
    message, _, _ = _run(config, [0.0, 0.0, 1e6, -3.0])
    assert (
        "controller fault: torque command k_l = 1e+06 N·m beyond 2 × the drive's "
        "max_torque_Nm, not sent" in message
    )
    for joint in JOINTS:  # enter motor mode, then the safe stop only
        assert [special_frame(d) for d in robot.received[joint]] == ["enter", None, "exit"]


@pytest.mark.parametrize(
    "stall_s, every_tick, reason",
    [
        (
            1.2e-3,
            True,
            r"loop overrun: 4 deadline misses in a row \(the last tick took \d+\.\d\d ms",
        ),
        # the tick after the stalled 20th, 150 ms late (less the slot's own)
        (
            150e-3,
            False,
            r"loop overrun: the tick at t = 0\.020 s started 1(49|[5-6]\d)\.\d ms late",
        ),
    ],
    ids=["1.2 ms every tick", "150 ms once"],
)
def test_a_late_loop_is_a_loop_overrun(config, robot, monkeypatch, stall_s, every_tick, reason):
    """Real time at 1 kHz; from the 20th tick each tick stalls, or one does once.

    Each case disarms the other rule, and the lateness allowed is 60 ms
    (12 x the real robot's), so that a busy machine's own hiccups before the
    20th tick (22 ms seen in a CI run) cannot end the run by it."""
    config.realtime_rate = 1.0
    config.watchdog.reply_deadline_s = 0.8e-3
    # The scripted drives' and boom's thread may lag on a busy machine.
    config.watchdog.reply_timeout_s = config.watchdog.boom_timeout_s = 0.1
    config.watchdog.max_late_replies = 1000
    if every_tick:
        config.watchdog.max_lateness_s = 1.0
    else:
        config.watchdog.max_missed_ticks = 1000
        config.watchdog.max_lateness_s = 60e-3
    real = CanTransport.exchange
    calls = {"n": 0}

    def slow(self, *args, **kwargs):
        calls["n"] += 1
        received = real(self, *args, **kwargs)
        if calls["n"] == 20 or (every_tick and calls["n"] > 20):
            time.sleep(stall_s)
        return received

    monkeypatch.setattr(CanTransport, "exchange", slow)
    message, _, _ = _run(config, np.zeros(4), duration_s=0.2)
    assert re.search(reason, message), message
    _last_frames_are_the_safe_stop(robot, config)


def test_a_signal_swallowed_by_another_error_is_still_known():
    """A signal that lands while a C extension converts arguments reaches
    Python as that call's TypeError (pybind's "incompatible function
    arguments"); the command asks `raised_signal` so that it still exits as
    the signal says (143 for SIGTERM), not as an internal error; a transport
    after the scope no longer sees it."""
    with raise_on_signals():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):  # the handler runs between bytecodes
                time.sleep(0)
        except Interrupted:
            pass  # swallowed, as the conversion does
        assert raised_signal() is not None and raised_signal().exit_code == 143
    assert raised_signal() is None  # the scope's end clears it ...
    assert last_scope_signal().exit_code == 143  # ... for the command to read
    with raise_on_signals():  # a new scope starts clean
        assert raised_signal() is None


def _signal_now(signum):
    os.kill(os.getpid(), signum)
    time.sleep(0.01)  # interrupted by the signal: its handler runs here


def test_repeats_of_a_signal_do_not_raise_again_while_the_run_unwinds(monkeypatch):
    """The first signal raises; repeats within REPEAT_WINDOW_S are recorded
    only (an exception raised again could cut the unwinding short anywhere);
    a signal after the window, a person pressing Ctrl-C again, raises again."""
    monkeypatch.setattr(signals, "REPEAT_WINDOW_S", 60.0)  # however slow the machine
    with raise_on_signals():
        with pytest.raises(Interrupted):
            _signal_now(signal.SIGINT)
        for _ in range(5):  # the rest of a burst: no exception
            _signal_now(signal.SIGINT)
        _signal_now(signal.SIGTERM)
        assert raised_signal().exit_code == 130  # the first names the run's end
        monkeypatch.setattr(signals, "REPEAT_WINDOW_S", 0.0)
        with pytest.raises(Interrupted):
            _signal_now(signal.SIGINT)


def test_the_heap_is_frozen_in_lockstep_too(config, robot, monkeypatch):
    """Silences count in wall-clock time in lockstep as well, and a full
    collection of the heap (tens of ms) would outlast a reply deadline: the
    lockstep loop also runs with the heap frozen, unfrozen at the end."""
    import gc

    calls = []
    real_freeze, real_unfreeze = gc.freeze, gc.unfreeze
    monkeypatch.setattr(gc, "freeze", lambda: (calls.append("freeze"), real_freeze()))
    monkeypatch.setattr(gc, "unfreeze", lambda: (calls.append("unfreeze"), real_unfreeze()))
    ticks = []
    _on_host_exchange(monkeypatch, 5, lambda: ticks.append(list(calls)))
    message, _, _ = _run(config, np.zeros(4), duration_s=0.01)
    assert message == ""
    assert ticks == [["freeze"]]  # frozen before the loop's ticks
    assert calls == ["freeze", "unfreeze"]
