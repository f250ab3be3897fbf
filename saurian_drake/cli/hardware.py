"""`saurian hardware` (walk the robot over CAN) and `saurian emulate`."""

import logging
import signal
import sys
import traceback
from pathlib import Path

from saurian_drake.cli.arguments import positive_float, positive_int
from saurian_drake.errors import SaurianError, ScenarioError
from saurian_drake.experiments.hardware_run import (
    HardwareRun,
    emulate,
    plan_lines,
)
from saurian_drake.experiments.outputs import check_output_file
from saurian_drake.experiments.replay import write_replay
from saurian_drake.experiments.runs import load_run
from saurian_drake.systems.hardware import inline
from saurian_drake.systems.hardware.budget import bus_loads, overloaded
from saurian_drake.systems.hardware.config import check_hardware
from saurian_drake.systems.hardware.interface import STOPPED_FROM_PAGE
from saurian_drake.systems.hardware.signals import Interrupted
from saurian_drake.systems.hardware.transport import BusUnavailable, CanFault
from saurian_drake.systems.scenario import load_scenario

log = logging.getLogger(__name__)


def _run_hardware(args) -> int:
    scenario = load_scenario(args.scenario)
    try:
        config = scenario.hardware  # the station must be the robot over CAN
    except ScenarioError as e:
        raise ScenarioError(f"{args.scenario}: {e}") from None
    try:
        check_hardware(config, period_s=scenario.controller.period_s)
    except ScenarioError as e:
        raise ScenarioError(f"{args.scenario}: {e}") from None
    output = Path(args.output)
    if args.record:  # written from the run's log after the run
        check_output_file(args.record, "--record")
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


def _walk_on_hardware(args, scenario, output: Path, loads) -> int:
    """The run; every way it ends is one line on stderr and an exit code."""
    run = HardwareRun(scenario, output, emulate=args.emulate, meshcat=args.meshcat)
    try:
        result = run.walk(steps=args.steps)
    except Interrupted as e:
        fault = run.fault
        after = f" (after the safe stop: {fault})" if fault and e.reason not in fault else ""
        print(f"saurian hardware: safe stop: {fault or e.reason}{after}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:  # before the session's handlers were in place
        print("saurian hardware: interrupted (SIGINT)", file=sys.stderr)
        return 130
    except SaurianError:
        raise
    except BusUnavailable as e:  # nothing was sent: the scenario names a bus not there
        raise ScenarioError(f"{args.scenario}: {e}") from None
    except (RuntimeError, CanFault) as e:  # the start failed
        print(f"saurian hardware: safe stop: {run.fault or e}", file=sys.stderr)
        return 1
    except Exception as e:  # a bug: the drives are stopped, the details go to a file
        output.mkdir(parents=True, exist_ok=True)
        details = output / "traceback.txt"
        details.write_text(traceback.format_exc())
        print(
            f"saurian hardware: safe stop: {run.fault or 'internal error'} "
            f"({type(e).__name__}: {e}; traceback in {details})",
            file=sys.stderr,
        )
        return 1
    fault = run.fault
    capture = run.capture_path
    run.write(result, loads)
    if args.record:
        write_replay(load_run(output, "--output"), Path(args.record))
        log.info("replay of the run in %s", args.record)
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
    speed = f"{m['mean_speed_mps']:.3f} m/s mean"
    if m.get("settled_steps") and m.get("settled_speed_mps") is not None:
        first = m["steps"] - m["settled_steps"] + 1
        speed += f", {m['settled_speed_mps']:.3f} over steps {first}-{m['steps']}"
    rms = m.get("tracking_error_rms_mrad") or []
    tracking = (
        f"tracking error RMS {'/'.join(f'{e:.2g}' for e in rms)} mrad; " if rms else ""
    )
    print(
        f"{m['steps']} steps over CAN{' (emulated)' if args.emulate else ''}, "
        f"{m['distance_m']:.2f} m in {m['sim_time_s']:.2f} s ({speed}, "
        f"step {m['mean_step_length_m']:.3f} m), {m['realtime_factor']:.1f}x real time; "
        f"{tracking}"
        f"ticks median {_us(t['tick_us']['median'])}, p99 {_us(t['tick_us']['p99'])}{misses}; "
        + (f"safe stop: {fault}" if fault else "stopped cleanly")
        + f". Results in {output}/"
        + (f", bus capture {capture}" if capture else "")
    )
    if run.emulator is not None and run.emulator.plant_failure:
        log.error("the emulated plant had stopped: %s", run.emulator.plant_failure)
    if fault:
        print(f"saurian hardware: safe stop: {fault}", file=sys.stderr)
    if run.stopped_from_page:  # a person's stop, as Ctrl-C is
        return 128 + signal.SIGINT
    return 1 if fault or m["fell"] else 0


def _run_emulate(args) -> int:
    emulator, capture = emulate(
        load_scenario(args.scenario),
        name=args.scenario,
        output=Path(args.output),
        duration_s=args.duration,
    )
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
            "metrics.json (with hardware.timing), log.npz, run.json (the robot and "
            "terrain, for `saurian replay`), tick_times.png (and .npz) and the "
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
    hardware.add_argument(
        "--record",
        metavar="FILE.html",
        help="after the run, write a standalone page that replays it offline from "
        "its log (the measured states), as `saurian walk --record` does for a walk",
    )
    hardware.add_argument(
        "--meshcat",
        action="store_true",
        help="show the run live in Meshcat (localhost; the URL is logged): the measured "
        "robot, each joint's commanded torque against the limit, the steps taken, and a "
        f"Stop button that is a safe stop (reason '{STOPPED_FROM_PAGE}', exit code 130, "
        "as for Ctrl-C); drawn by a process of its own",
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
