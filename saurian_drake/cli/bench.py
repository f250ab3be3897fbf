"""`saurian bench`: the cost of the walking diagram against the bare plant."""

import json
import logging
from pathlib import Path

from saurian_drake.cli.arguments import positive_int
from saurian_drake.experiments import bench as bench_module
from saurian_drake.experiments.bench import bench, write_markdown
from saurian_drake.experiments.realtime_bench import hardware_bench, table_lines
from saurian_drake.experiments.walk import DEFAULT_SCENARIO

log = logging.getLogger(__name__)


def _run_hardware(args) -> int:
    figures = hardware_bench(args.repeats, progress=lambda name: log.info("measured: %s", name))
    if args.json:
        print(json.dumps(figures, indent=2))
    else:
        print("\n".join(table_lines(figures)))
    return 0 if all(c["within_goal"] and not c["problems"] for c in figures["faults"]) else 1


def _run(args) -> int:
    if args.hardware:
        return _run_hardware(args)
    figures = bench(args.scenario, args.steps, repeats=args.repeats)
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    for key, value in figures.items():
        if isinstance(value, dict):
            value = ", ".join(f"{k} {v:.3f}" for k, v in value.items())
        elif isinstance(value, list):
            value = ", ".join(f"{v:.3f}" for v in value)
        elif isinstance(value, float):
            value = f"{value:.3f}"
        print(f"{key:28s} {value}")
    return 0


def _run_writing_markdown(args) -> int:
    """`saurian bench`, and with `--markdown FILE` its table into FILE."""
    if args.markdown is None:
        return _run(args)
    figures = bench(args.scenario, args.steps, repeats=args.repeats)
    scenario = "" if args.scenario == str(DEFAULT_SCENARIO) else f" {args.scenario}"
    command = (
        f"saurian bench{scenario} --steps {args.steps} --repeats {args.repeats} "
        f"--markdown {args.markdown}"
    )
    write_markdown(figures, args.markdown, command)
    print(json.dumps(figures, indent=2) if args.json else Path(args.markdown).read_text())
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "bench",
        help="measure the cost of the walking diagram against the bare plant",
        description=bench_module.__doc__.split("\n\n", 1)[1],
    )
    parser.add_argument(
        "scenario",
        nargs="?",
        default=str(DEFAULT_SCENARIO),
        help="walking scenario (default: diagrams/walk.yaml)",
    )
    parser.add_argument("--steps", type=positive_int, default=10, help="steps of the measured walk")
    parser.add_argument(
        "--repeats", type=positive_int, default=3, help="runs of the walk and of the bare station"
    )
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    kind = parser.add_mutually_exclusive_group()
    kind.add_argument(
        "--markdown",
        metavar="FILE.md",
        help="also write the figures as one Markdown table, stamped with the commit, the date "
        "and the machine (docs/performance.md includes docs/generated/bench.md)",
    )
    kind.add_argument(
        "--hardware",
        action="store_true",
        help="measure the hardware loop's schedule and safe stops by the wall clock instead "
        "(exit 1 if a stop misses 20 ms or goes wrong); the scenario and --steps are not used",
    )
    parser.set_defaults(func=_run_writing_markdown)
