"""`saurian replay`: the standalone replay page of a run folder written earlier."""

from pathlib import Path

from saurian_drake.experiments.outputs import check_output_file
from saurian_drake.experiments.replay import write_replay
from saurian_drake.experiments.runs import load_run
from saurian_drake.systems.scenario import load_scenario


def _run(args) -> int:
    run = load_run(args.run_dir)
    record = check_output_file(
        args.record if args.record else Path(args.run_dir) / "replay.html", "--record"
    )
    scenario = load_scenario(args.scenario) if args.scenario else None
    write_replay(run, record, scenario)
    m = run.metrics
    steps = m.get("steps")
    print(
        f"replay of {run.label}"
        + (f", {steps} steps" if isinstance(steps, int) else "")
        + f", {run.logs['t'][-1]:.2f} s: {record} (open it in a browser; it plays offline)"
    )
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "replay",
        help="the standalone Meshcat page that replays a run folder (walk or hardware)",
        description=(
            "Play a run written earlier (`saurian walk`'s or `saurian hardware`'s "
            "--output folder) back from its log: the measured states at every "
            "controller sample, drawn as `saurian walk --record` draws a walk, into "
            "a standalone page that plays offline. The robot and terrain are the "
            "run's run.json (every run writes it), the --scenario's, or else "
            "the default robot on level ground. A folder that is not a run is "
            "refused in one line (exit 2)."
        ),
    )
    parser.add_argument(
        "run_dir", metavar="RUN_DIR", help="a run folder (with log.npz, metrics.json)"
    )
    parser.add_argument(
        "--record",
        metavar="FILE.html",
        default=None,
        help="the page to write (default: RUN_DIR/replay.html)",
    )
    parser.add_argument(
        "--scenario",
        metavar="FILE.yaml",
        default=None,
        help="the run's scenario, for its robot and terrain (default: the run's "
        "run.json)",
    )
    parser.set_defaults(func=_run)
