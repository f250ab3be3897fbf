"""`saurian hardware` (walk the robot over CAN) and `saurian emulate`."""

import contextlib
import dataclasses
import logging
import sys
import time
import traceback
from pathlib import Path

import can
import numpy as np

from saurian_drake.cli.arguments import positive_float, positive_int
from saurian_drake.errors import SaurianError, ScenarioError
from saurian_drake.systems.hardware import inline, loopback
from saurian_drake.systems.hardware.budget import bus_loads, overloaded
from saurian_drake.systems.hardware.config import JOINTS, bus_of, check_hardware, drive_of
from saurian_drake.systems.hardware.signals import Interrupted, last_scope_signal
from saurian_drake.systems.hardware.transport import CanFault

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


def _run_hardware(args) -> int:
    from saurian_drake.systems.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    try:
        config = scenario.hardware  # the station must be the robot over CAN
    except ScenarioError as e:
        raise ScenarioError(f"{args.scenario}: {e}") from None
    check_hardware(config, period_s=scenario.controller.period_s)
    output = Path(args.output)
    loads = bus_loads(config, 1.0 / scenario.controller.period_s)
    for load in overloaded(config, loads):
        log.warning(
            "bus %d (%s) is loaded %.0f %% in the worst case, above %.0f %%",
            load.bus,
            load.name,
            100 * load.worst_case,
            100 * config.max_bus_load,
        )
    plan = plan_lines(args.scenario, scenario, output)
    if args.dry_run:
        print("\n".join(plan + ["(dry run: nothing sent)"]))
        return 0
    inline_buses = [i for i, b in enumerate(config.buses) if b.interface == inline.INTERFACE]
    if inline_buses and not args.emulate:
        raise ScenarioError(
            f"{args.scenario}: field 'station.buses[{inline_buses[0]}].interface': "
            f"{inline.INTERFACE} reaches only the emulator in this process: add --emulate "
            "(or name the robot's buses, e.g. socketcan)"
        )
    for line in plan:
        log.info("%s", line)
    return _walk_on_hardware(args, scenario, output, loads)


def _us(value: float | None) -> str:
    return "-" if value is None else f"{value:.0f} µs"


def _fault_of(session) -> str | None:
    return session.fault if session is not None else None


def _walk_on_hardware(args, scenario, output: Path, loads) -> int:
    """The run; every way it ends is one line on stderr and an exit code."""
    from saurian_drake.experiments.walk import walk, write_outputs
    from saurian_drake.systems.emulator.robot import CanRobotEmulator, EmulatorProcess
    from saurian_drake.systems.hardware.station import hardware_session

    session = emulator = None
    try:
        try:
            with contextlib.ExitStack() as stack:
                if args.emulate:
                    # Buses between processes: the emulator gets a process of its own
                    # (on inline buses it answers in this one, its plant in its own).
                    between = all(
                        b.interface == loopback.INTERFACE for b in scenario.hardware.buses
                    )
                    emulator = stack.enter_context(
                        (EmulatorProcess if between else CanRobotEmulator)(scenario)
                    )
                session = stack.enter_context(hardware_session(output))
                # Paced by the interface's own schedule, not by the simulator.
                result = walk(scenario=scenario, steps=args.steps)
        except (SaurianError, Interrupted):
            raise
        except Exception as e:  # a signal's exception may surface as another error
            if last_scope_signal() is None:
                raise
            raise last_scope_signal() from e
    except Interrupted as e:
        fault = _fault_of(session)
        after = f" (after the safe stop: {fault})" if fault and e.reason not in fault else ""
        print(f"saurian hardware: safe stop: {fault or e.reason}{after}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:  # before the session's handlers were in place
        print("saurian hardware: interrupted (SIGINT)", file=sys.stderr)
        return 130
    except SaurianError:
        raise
    except (RuntimeError, CanFault) as e:  # the start failed
        print(f"saurian hardware: safe stop: {_fault_of(session) or e}", file=sys.stderr)
        return 1
    except Exception as e:  # a bug: the drives are stopped, the details go to a file
        output.mkdir(parents=True, exist_ok=True)
        details = output / "traceback.txt"
        details.write_text(traceback.format_exc())
        print(
            f"saurian hardware: safe stop: {_fault_of(session) or 'internal error'} "
            f"({type(e).__name__}: {e}; traceback in {details})",
            file=sys.stderr,
        )
        return 1
    fault = session.fault
    capture = next((t.capture_path for t in session.transports if t.capture_path), None)
    timing = session.interfaces[0].timing
    stop = session.transports[0].stop_record
    result.metrics["hardware"] = {
        "safe_stop_reason": fault,
        "capture": str(capture) if capture else None,
        # Each drive's command period from the capture's timestamps (the
        # capture's own clock, not the loop's record).
        "capture_command_period_us": _capture_periods(capture, scenario),
        "emulated": bool(args.emulate),
        "bus_load": [dataclasses.asdict(load) for load in loads],
        "timing": {
            **timing.summary(),
            "duplicate_replies": session.interfaces[0].duplicate_replies,
        },
        "stop": dataclasses.asdict(stop) if stop else None,
        # Why the emulated plant stopped stepping, if it failed (the drives
        # then report a robot frozen, and the watchdog stops the run).
        "emulator_plant_failure": emulator.plant_failure if emulator else None,
    }
    write_outputs(result, output)
    timing.plot(output / "tick_times.png")
    np.savez_compressed(output / "tick_times.npz", **timing.arrays())
    m = result.metrics
    t = m["hardware"]["timing"]
    misses = (
        f", {t['deadline_misses']} deadline misses ({100 * t['deadline_miss_share']:.2f} %)"
        if t["deadline_misses"] is not None
        else " (lockstep)"
    )
    periods = [p for p in (m["hardware"]["capture_command_period_us"] or {}).values() if p["p99"]]
    if periods and t["deadline_misses"] is not None:
        low, high = (_us(f(p["median"] for p in periods)) for f in (min, max))
        medians = [low] if low == high else [low, high]
        misses += (
            f"; command period in the capture: median {' to '.join(medians)}, "
            f"p99 up to {_us(max(p['p99'] for p in periods))}"
        )
    print(
        f"{m['steps']} steps over CAN{' (emulated)' if args.emulate else ''}, "
        f"{m['distance_m']:.2f} m in {m['sim_time_s']:.2f} s ({m['mean_speed_mps']:.3f} m/s, "
        f"step {m['mean_step_length_m']:.3f} m), {m['realtime_factor']:.1f}x real time; "
        f"ticks median {_us(t['tick_us']['median'])}, p99 {_us(t['tick_us']['p99'])}{misses}; "
        + (f"safe stop: {fault}" if fault else "stopped cleanly")
        + f". Results in {output}/"
        + (f", bus capture {capture}" if capture else "")
    )
    if emulator is not None and emulator.plant_failure:
        log.error("the emulated plant had stopped: %s", emulator.plant_failure)
    if fault:
        print(f"saurian hardware: safe stop: {fault}", file=sys.stderr)
    return 1 if fault or m["fell"] else 0


def _capture_periods(capture: Path | None, scenario) -> dict | None:
    """Per joint, µs statistics of the intervals between the torque commands
    the capture saw the host send it (None without a capture file)."""
    from saurian_drake.systems.hardware.capture import command_intervals
    from saurian_drake.systems.hardware.timing import us_stats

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


def _run_emulate(args) -> int:
    from saurian_drake.systems.emulator.robot import CanRobotEmulator
    from saurian_drake.systems.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    config = scenario.hardware
    check_hardware(config, period_s=scenario.controller.period_s)
    for i, bus in enumerate(config.buses):
        if bus.interface == inline.INTERFACE:
            raise ScenarioError(
                f"{args.scenario}: field 'station.buses[{i}].interface': {inline.INTERFACE} "
                "joins the host and the emulator inside one process: use `saurian hardware "
                "--emulate`, or saurian_loopback buses for a host in another process"
            )
    if any(bus.interface == "virtual" for bus in config.buses):
        log.warning(
            "python-can's virtual interface reaches this process only: "
            "use `saurian hardware --emulate` for it, or saurian_loopback (or "
            "socketcan) buses between two processes"
        )
    capture = Path(args.output) / config.capture_file if config.capture_file else None
    emulator = CanRobotEmulator(scenario, capture_path=capture)
    try:
        emulator.__enter__()
    except (can.CanError, OSError, ValueError, ImportError) as e:
        emulator.__exit__(None, None, None)
        raise SaurianError(f"the scenario's buses cannot be opened: {e}") from None
    try:
        log.info(
            "emulating the robot%s; Ctrl-C ends",
            f" for {args.duration:g} s" if args.duration else "",
        )
        end = time.monotonic() + args.duration if args.duration else float("inf")
        while time.monotonic() < end:
            time.sleep(min(0.2, max(end - time.monotonic(), 0.0)))
    except KeyboardInterrupt:
        pass
    finally:
        emulator.__exit__(None, None, None)
    print(
        f"emulated {emulator.steps} plant steps ({emulator.time_s:.3f} s), "
        f"{emulator.frames_in} frames in, {emulator.frames_out} out"
        + (f"; bus capture {capture}" if capture else "")
    )
    return 0


def register(subparsers) -> None:
    hardware = subparsers.add_parser(
        "hardware",
        help="walk the robot over CAN (or its emulator): the hardware branch",
        description=(
            "Run the unchanged walking controller on the CAN hardware branch of "
            "the station, as described by the scenario's `hardware:` section "
            "(buses, drives, boom node, watchdog, real-time rate, capture); a "
            "scenario without one is refused. Every drive enters motor mode; each "
            "tick, on its slot of the wall clock, sends all torque commands and "
            "collects the replies and the boom frame. Any fault (a loop overrun, a "
            "silent drive, a stale or frozen boom node, a joint beyond its limits, "
            "a bad reply, a non-finite or out-of-bound command, a bus error, a "
            "fall, SIGINT, SIGTERM or SIGHUP) ends in the safe stop: zero torque "
            "and exit motor mode to every drive, as at every other end. Writes "
            "metrics.json (with hardware.timing), log.npz, tick_times.png (and .npz) and the "
            "plots of `saurian walk`, plus the bus capture, into the output "
            "folder. Exits with 1 after a safe stop or a fall, 128 + the signal's "
            "number after a signal (130, 143, 129). Without --emulate nothing but "
            "this interface is put on the bus."
        ),
    )
    hardware.add_argument(
        "scenario",
        help="scenario YAML with a `hardware:` section (required; e.g. "
        "diagrams/hil_virtual_can.yaml, diagrams/hil_realtime.yaml)",
    )
    hardware.add_argument(
        "--output",
        default="results/hardware",
        metavar="DIR",
        help="folder for the results (default: results/hardware)",
    )
    hardware.add_argument(
        "--steps",
        type=positive_int,
        default=None,
        metavar="N",
        help="support-leg exchanges to take, at least 1 (default: the scenario's)",
    )
    hardware.add_argument(
        "--dry-run",
        action="store_true",
        help="print the plan (buses, drives, rate, bus load) and send nothing",
    )
    hardware.add_argument(
        "--emulate",
        action="store_true",
        help="also run the emulated drives and boom node, on the scenario's buses: "
        "in this process on the virtual interface, in a process of its own on "
        "saurian_loopback buses (the whole robot over CAN without hardware); free "
        "running on its own wall clock in real time, in lockstep at realtime_rate 0",
    )
    hardware.set_defaults(func=_run_hardware)

    emulate = subparsers.add_parser(
        "emulate",
        help="be the robot on the CAN bus: emulated drives and boom node",
        description=(
            "Answer on the scenario's buses as the four MIT-mode drives and the "
            "boom sensor node do, backed by the Drake contact plant, free running "
            "on its own wall clock (realtime_rate > 0) or in lockstep (one "
            "control period per command set, realtime_rate 0), with the scenario's "
            "`hardware.emulator.faults`. For another process's host use buses "
            "both can reach (saurian_loopback on this machine, or socketcan); "
            "never on a bus with real drives."
        ),
    )
    emulate.add_argument("scenario", help="scenario YAML with a `hardware:` section")
    emulate.add_argument(
        "--duration",
        type=positive_float,
        default=None,
        metavar="S",
        help="wall-clock seconds to run (default: until Ctrl-C)",
    )
    emulate.add_argument(
        "--output",
        default="results/emulate",
        metavar="DIR",
        help="folder for the bus capture (default: results/emulate)",
    )
    emulate.set_defaults(func=_run_emulate)
