"""The walk on the robot over CAN (or its emulator), and the emulated robot.

What `saurian hardware` and `saurian emulate` run: `HardwareRun` walks the
unchanged controller on the CAN branch of the station inside a hardware
session (with the emulated drives and boom node if asked), then records the
loop's timing, the safe stop and the capture into the walk's metrics and
outputs (with `meshcat`, the live view of `experiments.live_view` watches
it, and its Stop button is a safe stop); `emulate` answers on a scenario's
buses as the robot until a duration or Ctrl-C; `plan_lines` says what a
run would do.
"""

import contextlib
import dataclasses
import logging
import time
from pathlib import Path

import numpy as np

from saurian_drake.errors import SaurianError, ScenarioError
from saurian_drake.experiments.live_view import LiveView
from saurian_drake.experiments.runs import write_run_record
from saurian_drake.experiments.walk import WalkResult, walk, write_outputs
from saurian_drake.systems.emulator.robot import CanRobotEmulator, EmulatorProcess
from saurian_drake.systems.hardware import inline, loopback
from saurian_drake.systems.hardware.budget import bus_loads
from saurian_drake.systems.hardware.capture import command_intervals
from saurian_drake.systems.hardware.config import JOINTS, bus_of, check_hardware, drive_of
from saurian_drake.systems.hardware.interface import STOPPED_FROM_PAGE
from saurian_drake.systems.hardware.signals import Interrupted, last_scope_signal
from saurian_drake.systems.hardware.station import hardware_session
from saurian_drake.systems.hardware.timing import us_stats

log = logging.getLogger(__name__)


def plan_lines(scenario_name: str, scenario, output: Path | None) -> list[str]:
    """What a run would do: rate, buses, drives, loads, watchdog, capture."""
    config = scenario.hardware
    rate = 1.0 / scenario.controller.period_s
    lines = [
        f"plan for {scenario_name}: {rate:g} Hz control rate "
        f"({scenario.controller.period_s * 1e3:g} ms), host id {config.host_id}, "
        + (
            "as fast as the replies come"
            if config.realtime_rate == 0
            else f"real-time rate {config.realtime_rate:g}"
        ),
    ]
    for load in bus_loads(config, rate):
        members = [
            f"{j} (id {drive_of(config, j).drive_id})"
            for j in JOINTS
            if bus_of(config, j) == load.bus
        ]
        if load.boom:
            members.append(
                f"boom node (id 0x{config.boom.frame_id:03X}, {1.0 / config.boom.period_s:g} Hz)"
            )
        flag = "  ABOVE THE CEILING" if load.worst_case > config.max_bus_load else ""
        lines.append(
            f"  bus {load.bus} {load.name} at {load.bitrate / 1e3:g} kbit/s: "
            f"{', '.join(members)}; load {100 * load.nominal:.1f} % nominal, "
            f"{100 * load.worst_case:.1f} % worst case "
            f"(ceiling {100 * config.max_bus_load:g} %){flag}"
        )
    for j in JOINTS:
        d = drive_of(config, j)
        lines.append(
            f"  {j}: direction {d.direction:+d}, gear {d.gear_ratio:g}, offset "
            f"{d.zero_offset_rad:g} rad, limits {d.limits_rad} rad, |torque| <= "
            f"{d.max_torque_Nm:g} N·m"
        )
    w = config.watchdog
    lines.append(
        f"  watchdog: replies within {w.reply_deadline_s * 1e3:g} ms of sending, a "
        f"drive silent > {w.reply_timeout_s * 1e3:g} ms or a boom frame older than "
        f"{w.boom_timeout_s * 1e3:g} ms stops the run"
        + (
            f"; more than {w.max_missed_ticks} deadline misses in a row or a tick "
            f"{w.max_lateness_s * 1e3:g} ms late is a loop overrun"
            if config.realtime_rate > 0
            else ""
        )
        + f"; the stop retries for {w.stop_deadline_s * 1e3:g} ms"
    )
    if config.realtime_rate > 0:
        for name, wanted in (("loop", config.scheduling), ("emulator", config.emulator.scheduling)):
            policy = f"SCHED_FIFO {wanted.fifo_priority}" if wanted.fifo_priority else "default"
            cpus = f"CPUs {wanted.cpus}" if wanted.cpus else "any CPU"
            polling = ", polling when idle" if wanted.poll_idle else ""
            lines.append(f"  {name} thread: {policy} scheduling, {cpus}{polling}")
    capture = output / config.capture_file if output and config.capture_file else None
    lines.append(f"  capture: {capture or 'none'}")
    return lines


class HardwareRun:
    """One walk on the CAN hardware branch, into `output`.

    `walk` runs it inside a hardware session (every way it ends is the safe
    stop), with the emulated robot on the scenario's buses if `emulate`:
    in a process of its own on saurian_loopback buses, in this one otherwise.
    With `meshcat` a live view (`experiments.live_view.LiveView`, a process
    of its own) shows the run from before the drives start until after
    their stop; its Stop button is the safe stop with the reason
    `STOPPED_FROM_PAGE` (`stopped_from_page`).
    `session`, `emulator` and `view` are kept as they start, so that the
    reason of a safe stop (`fault`) is known however the walk ended.
    """

    def __init__(self, scenario, output: Path, *, emulate: bool = False, meshcat: bool = False):
        self.scenario = scenario
        self.output = output
        self.emulate = emulate
        self.meshcat = meshcat
        self.session = None
        self.emulator = None
        self.view: LiveView | None = None

    @property
    def fault(self) -> str | None:
        """Why the session made its safe stop, if it did (None before it starts)."""
        return self.session.fault if self.session is not None else None

    @property
    def capture_path(self) -> Path | None:
        """The bus capture the session wrote, if any."""
        return next((t.capture_path for t in self.session.transports if t.capture_path), None)

    @property
    def stopped_from_page(self) -> bool:
        """Whether the live view's Stop button ended the run."""
        return self.fault == STOPPED_FROM_PAGE

    def walk(self, steps: int | None = None) -> WalkResult:
        """The walk; a signal that ended it is raised as its Interrupted."""
        try:
            with contextlib.ExitStack() as stack:
                if self.meshcat:  # up first, down last: it shows the start and the stop
                    self.view = stack.enter_context(LiveView(self.scenario))
                if self.emulate:
                    # Buses between processes: the emulator gets a process of its own
                    # (on inline buses it answers in this one, its plant in its own).
                    between = all(
                        b.interface == loopback.INTERFACE for b in self.scenario.hardware.buses
                    )
                    self.emulator = stack.enter_context(
                        (EmulatorProcess if between else CanRobotEmulator)(self.scenario)
                    )
                self.session = stack.enter_context(
                    hardware_session(
                        self.output, snapshot=self.view.snapshot if self.view else None
                    )
                )
                # Paced by the interface's own schedule, not by the simulator.
                return walk(scenario=self.scenario, steps=steps)
        except (SaurianError, Interrupted):
            raise
        except Exception as e:  # a signal's exception may surface as another error
            if last_scope_signal() is None:
                raise
            raise last_scope_signal() from e

    def write(self, result: WalkResult, loads) -> None:
        """Adds `hardware` (the safe stop, capture, bus loads, the loop's
        timing, the stop's record) to the walk's metrics and writes the walk's
        outputs, run.json (the robot and terrain, for a replay), tick_times.png
        and tick_times.npz into `output`."""
        session = self.session
        capture = self.capture_path
        timing = session.interfaces[0].timing
        stop = session.transports[0].stop_record
        result.metrics["hardware"] = {
            "safe_stop_reason": session.fault,
            "capture": str(capture) if capture else None,
            # Each drive's command period from the capture's timestamps (the
            # capture's own clock, not the loop's record).
            "capture_command_period_us": capture_periods(capture, self.scenario),
            "emulated": bool(self.emulate),
            "bus_load": [dataclasses.asdict(load) for load in loads],
            "timing": {
                **timing.summary(),
                "duplicate_replies": session.interfaces[0].duplicate_replies,
            },
            "stop": dataclasses.asdict(stop) if stop else None,
            # Why the emulated plant stopped stepping, if it failed (the drives
            # then report a robot frozen, and the watchdog stops the run).
            "emulator_plant_failure": self.emulator.plant_failure if self.emulator else None,
        }
        if self.view is not None:
            result.metrics["hardware"].update(live_view_metrics(self.view.summary, stop))
            result.metrics["stopped_by_user"] = self.stopped_from_page
        write_outputs(result, self.output)
        write_run_record(self.output, self.scenario, kind="hardware")  # for a replay
        timing.plot(self.output / "tick_times.png")
        np.savez_compressed(self.output / "tick_times.npz", **timing.arrays())


def live_view_metrics(summary, stop) -> dict:
    """metrics.json's `hardware.viewer_fps` and `hardware.live_view`: the
    viewer's frame rate and frames, the ticks it saw and missed, the steps it
    counted and, after a click on Stop, the times from the click (as the
    viewer saw it) to the stop's start and to its last exit frame (ms)."""
    clicked = summary.stop_clicked_at if summary else None

    def after_click(at):
        return (at - clicked) * 1e3 if clicked is not None and at is not None else None

    view = dataclasses.asdict(summary) if summary else {}
    view.pop("viewer_fps", None)
    view["click_to_stop_ms"] = after_click(stop.began_at if stop else None)
    view["click_to_last_exit_ms"] = after_click(stop.last_exit_at if stop else None)
    return {"viewer_fps": summary.viewer_fps if summary else None, "live_view": view}


def capture_periods(capture: Path | None, scenario) -> dict | None:
    """Per joint, µs statistics of the intervals between the torque commands
    the capture saw the host send it (None without a capture file)."""
    if capture is None or not capture.is_file():
        return None
    intervals = command_intervals(capture)
    config = scenario.hardware

    def of(joint):
        channel = config.buses[bus_of(config, joint)].channel
        # candump names a bus of a digit channel N "canN".
        names = (channel, f"can{channel}") if channel.isdigit() else (channel,)
        drive_id = drive_of(config, joint).drive_id
        return next((intervals[(n, drive_id)] for n in names if (n, drive_id) in intervals), [])

    return {j: us_stats(of(j)) for j in JOINTS}


def emulate(
    scenario, *, name: str, output: Path, duration_s: float | None = None
) -> tuple[CanRobotEmulator, Path | None]:
    """Runs the emulated robot on the scenario's buses for `duration_s` of
    wall time (None: until Ctrl-C); returns the emulator, closed, and its
    bus capture (into `output`, if the scenario names one). `name` (the
    scenario's file) starts the messages of a scenario it refuses."""
    config = scenario.hardware
    try:
        check_hardware(config, period_s=scenario.controller.period_s)
    except ScenarioError as e:
        raise ScenarioError(f"{name}: {e}") from None
    for i, bus in enumerate(config.buses):
        if bus.interface == inline.INTERFACE:
            raise ScenarioError(
                f"{name}: field 'station.buses[{i}].interface': {inline.INTERFACE} "
                "joins the host and the emulator inside one process: use `saurian hardware "
                "--emulate`, or saurian_loopback buses for a host in another process"
            )
    if any(bus.interface == "virtual" for bus in config.buses):
        log.warning(
            "python-can's virtual interface reaches this process only: "
            "use `saurian hardware --emulate` for it, or saurian_loopback (or "
            "socketcan) buses between two processes"
        )
    capture = output / config.capture_file if config.capture_file else None
    emulator = CanRobotEmulator(scenario, capture_path=capture)
    try:
        emulator.__enter__()  # on failure it has closed what it opened
    except ScenarioError as e:
        raise ScenarioError(f"{name}: {e}") from None
    try:
        log.info(
            "emulating the robot%s; Ctrl-C ends",
            f" for {duration_s:g} s" if duration_s else "",
        )
        end = time.monotonic() + duration_s if duration_s else float("inf")
        while time.monotonic() < end:
            time.sleep(min(0.2, max(end - time.monotonic(), 0.0)))
    except KeyboardInterrupt:
        pass
    finally:
        emulator.__exit__(None, None, None)
    return emulator, capture
