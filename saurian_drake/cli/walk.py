"""`saurian walk`: walk a scenario with the compound controller (the main job)."""

import logging
import time

import psutil

from saurian_drake.cli.arguments import non_negative_float, positive_int
from saurian_drake.errors import SaurianError, ScenarioError
from saurian_drake.experiments.outputs import check_output_file, check_output_folder, staged_folder
from saurian_drake.experiments.runs import write_run_record
from saurian_drake.experiments.stability import scenario_stability
from saurian_drake.experiments.walk import (
    DEFAULT_SCENARIO,
    OUTPUT_FILES,
    summary_line,
    walk,
    write_metrics,
    write_outputs,
    write_screenshots,
)
from saurian_drake.gaits.library import load_library
from saurian_drake.systems.scenario import load_scenario
from saurian_drake.systems.visualization import make_meshcat

log = logging.getLogger(__name__)

# A paced walk expected to take longer than this on the wall clock is
# warned about before it starts (s).
SLOW_WALK_S = 600.0


def _warn_if_slow(rate: float, scenario, steps: int) -> None:
    """Warns when --realtime RATE (> 0) makes the walk's `steps` steps of
    its gait last more than SLOW_WALK_S of wall time: legal, but likely a typo."""
    if rate <= 0:
        return
    period_s = load_library(scenario.gait.library).gait(scenario.gait.step_length_m).period_s
    wall_s = steps * period_s / rate
    if wall_s > SLOW_WALK_S:
        log.warning(
            "--realtime %g: %d steps of %.2f s will take about %.0f s (%.1f h) of wall time",
            rate,
            steps,
            period_s,
            wall_s,
            wall_s / 3600,
        )


def command_wall_time_s() -> float:
    """Seconds of wall time since this process started (imports included)."""
    return time.time() - psutil.Process().create_time()


def _run(args) -> int:
    # Everything the user named is checked before the walk starts.
    # A CAN scenario walks its robot in simulation (`saurian hardware` drives it).
    scenario = load_scenario(args.scenario).simulated()
    output = check_output_folder(args.output)
    record = check_output_file(args.record, "--record") if args.record else None
    if args.screenshots and not (args.meshcat or record):
        raise SaurianError("--screenshots needs --meshcat or --record (nothing to photograph)")
    steps = args.steps or scenario.steps
    _warn_if_slow(args.realtime, scenario, steps)
    log.debug("walking %s (%s steps) -> %s", args.scenario, steps, output)
    meshcat = None
    if args.meshcat or record:
        meshcat = make_meshcat(announce=args.meshcat)
        if args.meshcat:
            print(f"Meshcat: {meshcat.web_url()}", flush=True)
        else:
            log.info("recording the walk into %s (open it when the walk is done)", record)
    try:
        result = walk(
            scenario=scenario,
            steps=args.steps,
            meshcat=meshcat,
            live_controls=args.meshcat,
            realtime_rate=args.realtime,
            record_html=record,
        )
    except ScenarioError as e:  # a field the walk refused: name the file too
        raise ScenarioError(f"{args.scenario}: {e}") from None
    analysed = args.stability and not result.metrics["fell"]
    result.metrics["closed_loop_stability"] = scenario_stability(scenario) if analysed else None
    with staged_folder(output, OUTPUT_FILES) as staging:
        write_outputs(result, staging, scenario)
        write_run_record(staging, scenario, kind="walk")
        if args.screenshots:
            write_screenshots(meshcat, record, staging)
        # The whole command's wall time, beside the simulation loop's.
        result.metrics["command_wall_time_s"] = command_wall_time_s()
        write_metrics(result, staging)
    m = result.metrics
    if m["fell"]:
        log.error("fell after %d steps: %s", m["steps"], m["fall_reason"])
    print(summary_line(m, output))
    return 1 if m["fell"] else 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "walk",
        help="walk a scenario with the compound controller (the main job)",
        description=(
            "Simulate the robot walking under the GPI controller and the "
            "adaptive trajectory generator, starting on the gait's periodic "
            "orbit, until it has taken the requested steps or falls. Writes "
            "metrics.json, log.npz and plots into the output folder; exits "
            "with 1 after a fall."
        ),
    )
    parser.add_argument(
        "scenario",
        nargs="?",
        default=str(DEFAULT_SCENARIO),
        help="scenario YAML (default: diagrams/walk.yaml, flat ground)",
    )
    parser.add_argument(
        "--steps",
        type=positive_int,
        default=None,
        metavar="N",
        help="support-leg exchanges to take, at least 1 (default: the scenario's, 20)",
    )
    parser.add_argument(
        "--output",
        default="results/walk",
        metavar="DIR",
        help="folder for the results (default: results/walk); a rerun replaces the "
        "files of the earlier run once all the new ones are written",
    )
    parser.add_argument(
        "--meshcat",
        action="store_true",
        help="show the walk in Meshcat (prints the localhost URL), with a "
        "step-length slider, a push button and a stop button",
    )
    parser.add_argument(
        "--realtime",
        type=non_negative_float,
        default=0.0,
        metavar="RATE",
        help="pace the simulation at RATE x real time; 0 (the default) runs as fast as possible",
    )
    parser.add_argument(
        "--screenshots",
        action="store_true",
        help="save PNG screenshots of the live view and the recording into the output "
        "folder (with --meshcat or --record; needs Chromium and playwright)",
    )
    parser.add_argument(
        "--record",
        metavar="FILE.html",
        help="write a standalone page that replays the walk offline (without --meshcat "
        "no live view is offered: Meshcat runs only to record)",
    )
    parser.add_argument(
        "--no-stability",
        dest="stability",
        action="store_false",
        help="leave out the closed-loop Poincaré map of the gait (Sec. 4) from "
        "metrics.json; it takes about 3 s on the rigid model, 5 s on the contact plant",
    )
    parser.set_defaults(func=_run)
