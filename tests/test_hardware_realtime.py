"""The hardware loop in real time: its schedule, and the stop on every fault.

The schedule's rules are checked on a simulated wall clock (exact, whatever
the machine's load). Then every fault of `docs/hardware.md` runs by the
wall clock against the free-running emulator in a process of its own, over
loopback buses (saurian_drake/experiments/realtime_bench.py), slowed down
SCALE times (both clocks at real-time rate 1/SCALE, the watchdog's times
SCALE times longer) so that a busy machine's hiccups cannot end a run
before the fault under test: the stop's reason, every drive out of motor
mode and a measured stop time are checked. How fast the
stop is, by the wall clock, is `saurian bench --hardware`'s measurement on
a quiet machine (`docs/hardware.md`), never a test's.
"""

import gc
import logging
import os
import threading
import time
import uuid

import numpy as np
import pytest

from saurian_drake.experiments import realtime_bench
from saurian_drake.experiments.realtime_bench import (
    CASES,
    held_schedule,
    realtime_scenario,
    run_case,
)
from saurian_drake.systems.emulator.robot import CanRobotEmulator
from saurian_drake.systems.hardware import scheduling, timing
from saurian_drake.systems.hardware.config import JOINTS, drive_of
from saurian_drake.systems.hardware.protocol import JointScale
from saurian_drake.systems.hardware.transport import CanTransport

PERIOD_S = 1e-3
SCALE = 8.0


class FakeClock:
    """time.monotonic and time.sleep of a wall clock that only the test moves."""

    def __init__(self):
        self.now = 100.0

    def monotonic(self):
        return self.now

    def sleep(self, seconds):
        self.now += max(seconds, 0.0)


def paced(monkeypatch, work_s, **watchdog):
    """Runs ticks whose work takes work_s[k] of the fake wall clock: (timing, reasons)."""
    clock = FakeClock()
    monkeypatch.setattr(timing, "time", clock)
    rules = {"max_missed_ticks": 3, "max_lateness_s": 5e-3, **watchdog}
    loop = timing.LoopTiming(period_s=PERIOD_S, realtime_rate=1.0, **rules)
    reasons = []
    for k, work in enumerate(work_s):
        reasons.append(loop.pace(k * PERIOD_S))
        clock.now += work
    return loop, reasons


def test_late_ticks_do_not_push_the_later_ones(monkeypatch):
    """One tick of 3.5 ms among ticks of 0.3 ms: the next three start late
    and catch up, then every tick starts on its own slot (t0 + k T), so the
    schedule keeps its 1 kHz; only the long tick is a deadline miss."""
    work = np.full(40, 0.3e-3)
    work[10] = 3.5e-3
    loop, reasons = paced(monkeypatch, work)
    assert reasons == [None] * 40
    a = loop.arrays()
    lateness = a["lateness_s"]
    expected = np.zeros(40)
    expected[11:15] = [2.5e-3, 1.8e-3, 1.1e-3, 0.4e-3]
    np.testing.assert_allclose(lateness, expected, atol=1e-9)
    np.testing.assert_allclose(a["start_s"][15:], PERIOD_S * np.arange(15, 40), atol=1e-9)
    assert loop.misses == 1
    summary = loop.summary()
    assert summary["deadline_misses"] == 1 and summary["ticks"] == 40
    assert summary["command_period_us"]["median"] == pytest.approx(1000.0)
    assert summary["worst_lateness_us"] == pytest.approx(2500.0)


def test_a_loop_that_cannot_keep_its_slots_is_an_overrun(monkeypatch):
    """Ticks of 1.2 ms from the 5th on: the 4th miss in a row stops the run."""
    work = np.r_[np.full(5, 0.3e-3), np.full(20, 1.2e-3)]
    loop, reasons = paced(monkeypatch, work)
    first = next(k for k, r in enumerate(reasons) if r)
    assert first == 9  # ticks 5-8 overran their slots: four in a row
    assert reasons[first].startswith("loop overrun: 4 deadline misses in a row")


def test_a_tick_too_late_is_an_overrun(monkeypatch):
    """A stall of 8 ms: the next tick starts 7 ms late, beyond 5 ms."""
    work = np.full(20, 0.3e-3)
    work[10] = 8e-3
    _, reasons = paced(monkeypatch, work, max_missed_ticks=100)
    assert reasons[11] == "loop overrun: the tick at t = 0.011 s started 7.0 ms late (limit 5 ms)"
    assert all(r is None for r in reasons[:11])


class LateWakes(FakeClock):
    """A fake wall clock whose sleeps end late by `late[k]` at the k-th sleep
    (a machine that wakes a sleeping thread late), and which moves by
    `per_read` at every read (a spinning thread's time passing)."""

    def __init__(self, late, per_read=0.0):
        super().__init__()
        self.late, self.per_read, self.sleeps = dict(late), per_read, 0

    def monotonic(self):
        self.now += self.per_read
        return self.now

    def sleep(self, seconds):
        self.sleeps += 1
        self.now += max(seconds, 0.0) + self.late.get(self.sleeps, 0.0)


def test_the_machine_floor_counts_the_late_wakes(monkeypatch):
    """A loop doing nothing, on a clock that wakes it 0.4, 1.5 and 7 ms late
    at three of its 200 slots: the floor counts two ticks a period late, one
    beyond the 5 ms overrun limit, and the worst lateness; spinning, nothing
    sleeps, and on this clock nothing is late."""
    clock = LateWakes({20: 0.4e-3, 60: 1.5e-3, 120: 7e-3})
    monkeypatch.setattr(timing, "time", clock)
    floor = realtime_bench.machine_floor(0.2)
    assert floor["ticks"] == 200 and floor["wait"] == "sleep"
    assert floor["late_by_a_period"] == 2 and floor["late_beyond_overrun_limit"] == 1
    assert floor["worst_lateness_us"] == pytest.approx(7000.0)
    assert floor["command_period_us"]["median"] == pytest.approx(1000.0)
    clock = LateWakes({}, per_read=1e-5)
    monkeypatch.setattr(timing, "time", clock)
    monkeypatch.setattr(realtime_bench, "time", clock)
    floor = realtime_bench.machine_floor(0.2, wait="spin")
    assert floor["ticks"] == 200 and clock.sleeps == 0
    assert floor["late_by_a_period"] == 0 and floor["worst_lateness_us"] < 20.0


def test_the_free_running_emulator_keeps_its_own_clock():
    """Once every drive has had a torque command, the plant steps on its own
    wall clock whether the host sends or not, never faster than 1 kHz, and
    the boom node broadcasts (in this process, on virtual buses)."""
    scenario, x0 = realtime_scenario()
    tag = uuid.uuid4().hex[:8]
    for bus in scenario.hardware.buses:
        bus.interface, bus.channel = "virtual", f"free-{bus.channel}-{tag}"
    config = scenario.hardware
    zero = {j: JointScale(drive_of(config, j)).torque_command(0.0) for j in JOINTS}
    with CanRobotEmulator(scenario, initial_state=x0) as dut:
        with CanTransport(config) as host:
            host.start()
            assert dut.steps == 0  # held until the first command set
            host.exchange(zero)
            began, steps = time.monotonic(), dut.steps
            time.sleep(0.3)
            elapsed, stepped = time.monotonic() - began, dut.steps - steps
            booms = host.exchange(zero).boom
    assert 0.25 * elapsed / 1e-3 < stepped <= elapsed / 1e-3 + 2
    assert booms is not None


def test_the_station_holds_in_real_time():
    """A quarter of a second at 1 kHz of the tick clock (slowed down) against
    the emulator's process: every tick recorded, the record consistent with
    the schedule's rules."""
    message, summary, a = held_schedule(0.25, scale=SCALE)
    assert message == "", message
    assert summary["mode"] == "real time" and summary["ticks"] == pytest.approx(250, abs=2)
    assert summary["slot_us"] == pytest.approx(1e3 * SCALE)
    assert summary["deadline_misses"] == int(np.sum(a["duration_s"] > summary["slot_us"] * 1e-6))
    assert np.all(a["lateness_s"] >= 0.0) and np.all(np.diff(a["start_s"]) > 0.0)


def test_the_heap_is_frozen_while_the_loop_runs(monkeypatch):
    """A full collection of Python's heap takes tens of ms: the loop runs
    with the heap frozen (nothing scanned again), and the session's end
    unfreezes it (counting the frozen objects walks them all, ~10 ms: once)."""
    calls, frozen, exchanges = [], [], [0]
    real_freeze, real_unfreeze, real = gc.freeze, gc.unfreeze, CanTransport.exchange
    monkeypatch.setattr(gc, "freeze", lambda: (calls.append("freeze"), real_freeze()))
    monkeypatch.setattr(gc, "unfreeze", lambda: (calls.append("unfreeze"), real_unfreeze()))

    def exchange(self, *args, **kwargs):
        exchanges[0] += 1
        if exchanges[0] == 20:
            frozen.append(gc.get_freeze_count())
        return real(self, *args, **kwargs)

    monkeypatch.setattr(CanTransport, "exchange", exchange)
    message, summary, _ = held_schedule(0.05, scale=SCALE)
    assert message == "" and summary["ticks"] >= 49
    assert calls == ["freeze", "unfreeze"]
    assert frozen[0] > 0.5 * len(gc.get_objects())  # most of the heap: Drake's, numpy's
    assert gc.get_freeze_count() == 0


def _fifo_allowed() -> bool:
    """Whether the OS lets this process's threads take SCHED_FIFO (asked in a
    thread of its own, which then ends)."""
    answer = []
    probe = threading.Thread(target=lambda: answer.append(not scheduling.place(1, [])[1]))
    probe.start()
    probe.join()
    return answer[0]


def test_the_loop_runs_where_the_scenario_says_then_returns(monkeypatch, caplog):
    """hil_realtime.yaml: SCHED_FIFO 50 on CPU 0 while the loop runs (or, where
    the OS refuses, a warning that says so), and as before after the session."""
    before, during, real = scheduling.current(), [], CanTransport.exchange

    def exchange(self, *args, **kwargs):
        if not during:
            during.append(scheduling.current())
        return real(self, *args, **kwargs)

    monkeypatch.setattr(CanTransport, "exchange", exchange)
    with caplog.at_level(logging.WARNING, logger="saurian_drake.systems.hardware.interface"):
        message, _, _ = held_schedule(0.02, scale=SCALE)
    assert message == "", message
    if _fifo_allowed():
        assert during[0] == scheduling.Placement(os.SCHED_FIFO, 50, frozenset({0}))
    else:
        assert "the OS refused SCHED_FIFO priority 50" in caplog.text
    assert scheduling.current() == before


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_every_fault_ends_in_the_safe_stop_in_real_time(case, capsys):
    """Every drive ends out of motor mode, the reason is named, and the
    time from the fault to the last exit frame is measured (and printed)."""
    outcome = run_case(case, scale=SCALE)
    assert outcome.problems(case) == [], outcome
    assert outcome.message == f"safe stop: {outcome.reason.split('; still in motor mode')[0]}" or (
        case.host is not None and outcome.message in ("", "interrupted")
    )
    with capsys.disabled():
        print(f"\n{case.name}: fault to last exit frame {outcome.stop_ms:.1f} ms (x{SCALE:g})")
