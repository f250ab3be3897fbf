"""`saurian bench --hardware`: the hardware loop's wall-clock figures.

The CAN station ticks at 1 kHz of wall time under a joint PD made of Drake's
compiled primitives (a few µs a tick), over loopback buses, against the
free-running emulator in a process of its own (`diagrams/hil_realtime.yaml`,
the real robot's watchdog and scheduling, its inline buses replaced by
loopback ones: every frame, the stop's too, then crosses a process
boundary, as it would a wire), so that the schedule and the safe stop are
measured without the walking controller's cost:

- the schedule: the station held for 2 s; the command period, the tick's
  duration, deadline misses and the worst start lateness;
- the machine's floor: a loop that does nothing but keep the same schedule,
  placed where the loop runs (`machine_floor`): how late this machine alone
  wakes a 1 kHz thread, whatever the loop does: asleep on a CPU that halts
  when idle, asleep on one kept polling (`scheduling.poll_idle`, as the loop
  runs), and spinning, to tell the cost of waking a halted CPU;
- every fault of the table in docs/hardware.md: the time from the moment it acted (the
  emulator's or the host's wall clock) to the last "exit motor mode" a drive
  received; the goal is at most 20 ms.

Wall-clock figures are a measurement on a quiet machine, never a test: the
suite checks what each stop does (tests/test_hardware_realtime.py runs these
cases with the watchdog's times scaled up), this measures how fast it is.
"""

import contextlib
import dataclasses
import logging
import math
import os
import re
import signal
import threading
import time
from typing import Callable

import can
import numpy as np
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

from saurian_drake.experiments.simulate import initial_state
from saurian_drake.model.resources import scenario_path
from saurian_drake.systems.emulator.robot import EmulatorProcess
from saurian_drake.systems.hardware import loopback, scheduling
from saurian_drake.systems.hardware.config import (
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
)
from saurian_drake.systems.hardware.loopback import LoopbackBus, free_udp_ports
from saurian_drake.systems.hardware.protocol import EXIT_MOTOR_MODE
from saurian_drake.systems.hardware.station import MakeCanHardwareStation, hardware_session
from saurian_drake.systems.hardware.timing import LoopTiming
from saurian_drake.systems.hardware.transport import CanTransport
from saurian_drake.systems.scenario import load_scenario

log = logging.getLogger(__name__)

REALTIME = scenario_path("hil_realtime.yaml")
# The posture held, and the hips' sway about it (rad, Hz): the joints move,
# so a frozen boom node can be told from a robot standing still.
POSTURE = np.array([-0.3, 0.3, 0.1, 0.1])
SWAY_RAD, SWAY_HZ = 0.1, 2.0
KP, KD = 15.0, 0.5
# The watchdog's wall-clock times, which a slowed-down run scales (see
# realtime_scenario).
SCALED = (
    "reply_deadline_s",
    "reply_timeout_s",
    "boom_timeout_s",
    "boom_frozen_s",
    "max_lateness_s",
    "stop_deadline_s",
)
# The rules a case arms (those not armed are loosened).
SILENCE, AGE, OVERRUN, JUMP = ("reply_timeout_s",), ("boom_timeout_s",), ("overrun",), ("jump",)
NEITHER = ()
# Emulator faults start at this emulated time, host faults at this tick.
FAULT_START_S, HOST_FAULT_TICK = 0.05, 100
RUN_S = 0.5
STOP_GOAL_MS = 20.0


def realtime_scenario(*faults, armed=NEITHER, scale: float = 1.0):
    """hil_realtime.yaml standing, on free loopback ports, with the emulator's faults.

    `scale` slows the whole run down: the host's and the emulator's clocks
    run at real-time rate 1/scale, and the watchdog's wall-clock times are
    multiplied by scale, so every rule is the same in the tick clock's
    time while a busy machine's hiccups weigh scale times less (1: the real
    robot's real time). Only the rules under study are the real robot's: the loop-overrun rule
    (unless `armed` has "overrun"), the position-jump rule (unless it has
    "jump") and of the silence and age timeouts those not `armed` are
    loosened (to a second, to π rad and to a second), so that a shared
    machine's hiccups cannot end a run before the fault it measures: an
    emulator's process held up for a few ms catches up by stepping its plant
    at once, and its joints then seem to jump."""
    scenario = load_scenario(REALTIME)
    watchdog = scenario.hardware.watchdog
    scenario.hardware.realtime_rate /= scale
    for name in SCALED:
        setattr(watchdog, name, scale * getattr(watchdog, name))
    if "overrun" not in armed:
        watchdog.max_missed_ticks = 1_000_000
        watchdog.max_lateness_s = 1.0
    if "jump" not in armed:
        watchdog.position_jump_rad = math.pi
    for name in {"reply_timeout_s", "boom_timeout_s"} - set(armed):
        setattr(watchdog, name, 1.0 * max(scale, 1.0))
    first = free_udp_ports(2 * len(scenario.hardware.buses))
    for i, bus in enumerate(scenario.hardware.buses):
        bus.interface, bus.channel = loopback.INTERFACE, str(first + 2 * i)
    scenario.initial.joints_rad = list(POSTURE)
    scenario.hardware.emulator.faults = list(faults)
    return scenario, initial_state(scenario)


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


# ---- host faults: injected right after the host's HOST_FAULT_TICK-th exchange


@contextlib.contextmanager
def _patched(owner, name, value):
    previous = getattr(owner, name)
    setattr(owner, name, value)
    try:
        yield
    finally:
        setattr(owner, name, previous)


@contextlib.contextmanager
def _at_tick(n: int, action: Callable[[], None], injected: dict):
    """Runs action() right after the host's n-th exchange; `injected["t"]` when."""
    real = CanTransport.exchange
    calls = [0]

    def exchange(self, *args, **kwargs):
        calls[0] += 1
        if calls[0] == n:
            injected["t"] = time.time()
            action()
        return real(self, *args, **kwargs)

    with _patched(CanTransport, "exchange", exchange):
        yield


@contextlib.contextmanager
def _late_interrupts_absorbed():
    """SIGINTs after the session's end are absorbed here, not raised."""
    previous = signal.signal(signal.SIGINT, lambda signum, frame: None)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


# Each takes the run's ExitStack (for what must be undone after the run) and
# the watchdog's scale.


def _sigterm(stack, scale):
    os.kill(os.getpid(), signal.SIGTERM)


def _ctrl_c_burst(stack, scale):
    """20 SIGINTs over 2 ms, from another thread: most land during the stop."""

    def burst():
        for _ in range(20):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1e-4)

    thread = threading.Thread(target=burst)
    thread.start()
    stack.callback(thread.join)


def _stall(stack, scale):
    """The loop stalls 1.6 × max_lateness_s (8 ms on the real robot's watchdog)."""
    time.sleep(1.6 * 5e-3 * scale)


def _transmit_buffer_full(stack, scale):
    """Every host send refused for 15 ms (the emulator is another process)."""
    real_send = LoopbackBus.send
    until = time.monotonic() + 0.015 * scale

    def send(self, msg, timeout=None):
        if time.monotonic() < until:
            raise can.CanOperationError("Transmit buffer full")
        return real_send(self, msg, timeout)

    LoopbackBus.send = send
    stack.callback(setattr, LoopbackBus, "send", real_send)


# ---- the cases


@dataclasses.dataclass
class Case:
    """One fault: injected by the emulator (`fault`), by the host at its
    HOST_FAULT_TICK-th exchange (`host`), or a torque command of 1e6 N·m at
    0.1 s (`kick`); `reason` is the stop's expected reason (a regex)."""

    name: str
    detected: str
    reason: str
    fault: object = None
    host: Callable | None = None
    armed: tuple = NEITHER
    kick: bool = False


N = r"\d+\.\d"
CASES = [
    Case("a drive goes silent (`StopDrive`)", "no reply for more than `reply_timeout_s`",
         rf"^drive k_l \(id 3, bus 0\): no reply for {N} ms",
         fault=StopDrive(joint="k_l", start_s=FAULT_START_S), armed=SILENCE),
    Case("a drive drops every reply (`DropReplies`)", "the same",
         rf"^drive h_r .*: no reply for {N} ms",
         fault=DropReplies(joint="h_r", share=1.0, start_s=FAULT_START_S), armed=SILENCE),
    Case("a drive answers 0.5 s late (`DelayReplies`)",
         "the same; its late answers cannot confirm the stop",
         rf"^drive h_r .*: no reply for {N}",
         fault=DelayReplies(joint="h_r", delay_s=0.5, start_s=FAULT_START_S), armed=SILENCE),
    Case("random position, rate and torque bytes (`CorruptBytes`)",
         "a position jump, a rate or a torque beyond its bound",
         r"^drive k_l .*: implausible reply",
         fault=CorruptBytes(joint="k_l", start_s=FAULT_START_S), armed=JUMP),
    Case("random rate and torque bytes only (`first_byte: 3`)", "the rate and torque bounds",
         r"^drive k_l .*: implausible reply, (rate|torque) ",
         fault=CorruptBytes(joint="k_l", start_s=FAULT_START_S, first_byte=3)),
    Case("a reply with another drive's id (`WrongId`)", "unknown id: ends the tick's wait",
         r"^reply from unknown drive id 9 on bus 1; still in motor mode: k_r",
         fault=WrongId(joint="k_r", answer_id=9, start_s=FAULT_START_S)),
    Case("the position drifts out of its limits (`PositionOutOfRange`)", "joint limits",
         r"^drive k_l .*: position 2\.4\d* rad beyond its limits",
         fault=PositionOutOfRange(joint="k_l", drift_rad_per_s=10.0, start_s=FAULT_START_S)),
    Case("the boom node goes silent (`StopBoom`)", "no frame for more than `boom_timeout_s`",
         rf"^boom node: no frame for {N} ms", fault=StopBoom(start_s=FAULT_START_S), armed=AGE),
    Case("the boom node repeats one frame (`FreezeBoom`)",
         "bit-identical frames for more than `boom_frozen_s` while a joint moves",
         rf"^boom node: frozen, the same frame for {N} ms",
         fault=FreezeBoom(start_s=FAULT_START_S), armed=AGE),
    Case("an error frame (`ErrorFrame`)", "ends the tick's wait at once",
         r"^bus 1 \(saurian_loopback:\d+\): error frame",
         fault=ErrorFrame(bus=1, start_s=FAULT_START_S)),
    Case("bus-off (`BusOff`)", "the same", r"^bus 0 \(saurian_loopback:\d+\): bus-off",
         fault=BusOff(bus=0, start_s=FAULT_START_S)),
    Case("SIGTERM (or SIGHUP, Ctrl-C)", "a handler raises in the loop",
         r"^terminated by SIGTERM$", host=_sigterm),
    Case("a burst of 20 Ctrl-C in 2 ms", "the same; the burst waits for the stop",
         r"^interrupted \(SIGINT\)$", host=_ctrl_c_burst),
    Case("the loop stalls 8 ms", "loop overrun (`max_lateness_s`, `max_missed_ticks`)",
         r"^loop overrun: the tick at t = ", host=_stall, armed=OVERRUN),
    Case("the transmit buffer is full for 15 ms", "commands refused; the stop retries",
         r"^bus \d \(saurian_loopback:\d+\): send failed: Transmit buffer full$",
         host=_transmit_buffer_full),
    Case("a torque command of 1e6 N·m", "beyond `max_command_ratio` × `max_torque_Nm`",
         r"controller fault: torque command h_l = 1e\+06 N·m", kick=True),
]  # fmt: skip


@dataclasses.dataclass
class Outcome:
    """What a case's run did: the stop's reason and status message, the
    drives whose last frame was not "exit motor mode", and the time from the
    fault to the last exit frame a drive received (ms; None if the fault
    never acted, with `note` saying why)."""

    case: str
    reason: str | None
    message: str
    still_in_motor_mode: list
    stop_ms: float | None
    note: str = ""

    def problems(self, case: Case) -> list:
        """What is wrong with this outcome (empty: the stop did its job)."""
        found = []
        if not self.reason or not re.search(case.reason, self.reason):
            found.append(f"stop reason {self.reason!r} is not /{case.reason}/")
        if self.still_in_motor_mode:
            found.append(f"still in motor mode: {', '.join(self.still_in_motor_mode)}")
        if self.stop_ms is None or not (self.stop_ms > 0 and math.isfinite(self.stop_ms)):
            found.append(f"no stop time ({self.note or 'no exit frame received'})")
        return found


def run_case(case: Case, scale: float = 1.0, duration_s: float = RUN_S) -> Outcome:
    """One case in real time against the emulator's process."""
    scenario, x0 = realtime_scenario(
        *([case.fault] if case.fault is not None else []), armed=case.armed, scale=scale
    )
    if isinstance(case.fault, PositionOutOfRange):  # the PD answers the drift with
        scenario.hardware.watchdog.max_command_ratio = 10.0  # more than 2 × 5 N·m
    kick = None
    if case.kick:
        values = np.zeros((4, 3))
        values[0, 1:] = 1e6
        kick = PiecewisePolynomial.ZeroOrderHold([0.0, 0.1, 10.0], values)
    injected = {}
    with contextlib.ExitStack() as stack:
        if case.host is not None:
            stack.enter_context(_late_interrupts_absorbed())
            stack.enter_context(
                _at_tick(HOST_FAULT_TICK, lambda: case.host(stack, scale), injected)
            )
        emulator = stack.enter_context(EmulatorProcess(scenario, initial_state=x0))
        message = ""
        try:
            with hardware_session() as session:
                simulator = Simulator(held_station(scenario, kick=kick))
                simulator.Initialize()
                message = simulator.AdvanceTo(duration_s).message()
        except KeyboardInterrupt:
            message = "interrupted"
        except RuntimeError as e:  # the start failed (Drake reports its event's status)
            message = str(e).strip().splitlines()[-1]
    if case.fault is not None:
        began, note = emulator.fault_time, "the run stopped before the fault acted"
    elif case.host is not None:
        began, note = injected.get("t"), "the run stopped before the fault was injected"
    else:  # found in the tick that computed it: from the stop's start
        record = session.transports[0].stop_record
        began, note = (record.began_at if record else None), "no stop"
    exits = [t for t in emulator.exit_received_at.values() if t is not None]
    stop_ms = 1e3 * (max(exits) - began) if exits and began is not None else None
    return Outcome(
        case=case.name,
        reason=session.fault,
        message=message,
        still_in_motor_mode=[j for j in JOINTS if emulator.last_received.get(j) != EXIT_MOTOR_MODE],
        stop_ms=stop_ms,
        note=note if began is None else "",
    )


def held_schedule(duration_s: float = 2.0, scale: float = 1.0) -> tuple[str, dict, dict]:
    """(status message, timing summary, per-tick arrays) of the station held in real time."""
    scenario, x0 = realtime_scenario(scale=scale)
    with EmulatorProcess(scenario, initial_state=x0):
        try:
            with hardware_session() as session:
                simulator = Simulator(held_station(scenario))
                simulator.Initialize()
                message = simulator.AdvanceTo(duration_s).message()
        except RuntimeError as e:  # the start failed (Drake reports its event's status)
            message = str(e).strip().splitlines()[-1]
    timing = session.interfaces[0].timing
    return message or (session.fault or ""), timing.summary(), timing.arrays()


# How the floor's loop waits for its slots, as the tables say it.
_WAITING = {"sleep": "asleep", "poll": "asleep, its CPU polling", "spin": "spinning"}


def machine_floor(duration_s: float = 5.0, *, wait: str = "sleep") -> dict:
    """The schedule of a loop that does no work, in a thread placed as
    hil_realtime.yaml places the loop (`hardware.scheduling`), for
    `duration_s` of wall time: its command period, worst lateness and how
    often it woke a period late, or beyond the overrun limit (the ticks
    catching up after a late one are not counted again).

    `wait` is how it waits for each slot: "sleep", on a CPU left to halt
    when idle; "poll", asleep on a CPU kept polling (`scheduling.poll_idle`,
    needs root); "spin", without sleeping, at the OS's default policy (a
    SCHED_FIFO thread that never sleeps is throttled). The difference
    between the first and the others is what waking a halted CPU costs this
    machine (on a virtual machine: its host's scheduling)."""
    if wait not in _WAITING:
        raise ValueError(f"wait must be one of {', '.join(_WAITING)}, got {wait!r}")
    spin = wait == "spin"
    scenario, _ = realtime_scenario(armed=OVERRUN)
    config, period = scenario.hardware, scenario.controller.period_s
    timing = LoopTiming(
        period_s=period, realtime_rate=1.0, max_missed_ticks=1_000_000, max_lateness_s=math.inf
    )

    def loop():
        priority = 0 if spin else config.scheduling.fifo_priority
        before, refused = scheduling.place(
            priority, config.scheduling.cpus, poll_idle=wait == "poll"
        )
        for what in refused:  # the row then measures less than it says
            log.warning("machine floor (%s): the OS refused %s", _WAITING[wait], what)
        try:
            timing.pace(0.0)
            t0 = timing.tick_start  # the first slot's start
            for k in range(1, round(duration_s / period)):
                while spin and time.monotonic() < t0 + k * period:
                    pass
                timing.pace(k * period)
        finally:
            scheduling.restore(before)

    thread = threading.Thread(target=loop, name="saurian-floor")
    thread.start()
    thread.join()
    summary, late = timing.summary(), timing.arrays()["lateness_s"]

    def episodes(limit):  # late ticks, those catching up after them not counted again
        beyond = late > limit
        return int(np.sum(beyond[1:] & ~beyond[:-1]) + beyond[0])

    return {
        "wait": wait,
        "ticks": summary["ticks"],
        "command_period_us": summary["command_period_us"],
        "worst_lateness_us": summary["worst_lateness_us"],
        "late_by_a_period": episodes(period),
        "late_beyond_overrun_limit": episodes(config.watchdog.max_lateness_s),
    }


def hardware_bench(repeats: int = 1, progress=None) -> dict:
    """The schedule and every case, `repeats` times each (see the module docstring)."""
    load = os.getloadavg()[0]
    schedules, floors = [], []
    for _ in range(repeats):
        floors += [machine_floor(wait=wait) for wait in _WAITING]
        message, summary, _ = held_schedule()
        schedules.append({"fault": message or None, **summary})
    cases = []
    for case in CASES:
        outcomes = [run_case(case) for _ in range(repeats)]
        if progress:
            progress(case.name)
        times = [o.stop_ms for o in outcomes if o.stop_ms is not None]
        cases.append(
            {
                "fault": case.name,
                "detected": case.detected,
                "stop_ms": times,
                "within_goal": bool(times) and max(times) <= STOP_GOAL_MS,
                "problems": sorted({p for o in outcomes for p in o.problems(case)}),
                "reasons": [o.reason for o in outcomes],
            }
        )
    return {
        "load_average_1min_before": load,
        "stop_goal_ms": STOP_GOAL_MS,
        "machine_floor": floors,
        "schedule": schedules,
        "faults": cases,
    }


def table_lines(figures: dict) -> list[str]:
    """The tables of the figures (as docs/hardware.md shows them)."""

    def span(values, unit=""):
        values = [v for v in values if v is not None]
        if not values:
            return "-"
        low, high = min(values), max(values)
        return (
            f"{low:.1f}{unit}"
            if math.isclose(low, high, abs_tol=0.05)
            else (f"{low:.1f}-{high:.1f}{unit}")
        )

    lines = [
        f"load average over the minute before: {figures['load_average_1min_before']:.2f}",
        "",
        "| run | ticks | command period median / p99 | tick median / p99 | deadline misses |"
        " worst lateness | stopped by |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for s in figures["schedule"]:
        lines.append(
            f"| station under a compiled joint PD, 2 s | {s['ticks']} | "
            f"{s['command_period_us']['median']:.0f} / {s['command_period_us']['p99']:.0f} µs | "
            f"{s['tick_us']['median']:.0f} / {s['tick_us']['p99']:.0f} µs | "
            f"{100 * s['deadline_miss_share']:.2f} % | {s['worst_lateness_us'] / 1e3:.1f} ms | "
            f"{s['fault'] or '-'} |"
        )
    for f in figures["machine_floor"]:
        late = f"{f['late_by_a_period']} / {f['late_beyond_overrun_limit']}"
        lines.append(
            f"| a loop doing nothing, placed as the loop, {_WAITING[f['wait']]}, "
            f"{f['ticks'] / 1e3:g} s | "
            f"{f['ticks']} | "
            f"{f['command_period_us']['median']:.0f} / {f['command_period_us']['p99']:.0f} µs | "
            f"- | started a period / beyond the limit late: {late} | "
            f"{f['worst_lateness_us'] / 1e3:.1f} ms | - |"
        )
    lines += [
        "",
        "| fault | how it is detected | fault → last exit frame | ≤ 20 ms | problems |",
        "| --- | --- | --- | --- | --- |",
    ]
    for c in figures["faults"]:
        lines.append(
            f"| {c['fault']} | {c['detected']} | {span(c['stop_ms'], ' ms')} | "
            f"{'yes' if c['within_goal'] else 'NO'} | {'; '.join(c['problems']) or '-'} |"
        )
    return lines
