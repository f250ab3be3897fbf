"""`saurian bench`: the cost of the walking diagram against the bare plant."""

import json
import logging
from pathlib import Path

from saurian_drake.cli.arguments import positive_int
from saurian_drake.experiments import bench as bench_module
from saurian_drake.experiments.bench import bench, write_markdown
from saurian_drake.experiments.live_view_bench import live_view_bench, snapshot_cost
from saurian_drake.experiments.live_view_bench import table_lines as live_view_table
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


def _run_live_view(args) -> int:
    runs = live_view_bench(
        args.scenario,
        repeats=args.repeats,
        steps=args.steps,
        progress=lambda r: log.info("run (page %s): %s", "open" if r["page"] else "none", r),
    )
    cost = snapshot_cost()
    if args.json:
        print(json.dumps({"runs": runs, "tick_cost_ns": cost}, indent=2))
        return 0
    command = (
        f"saurian bench {args.scenario} --live-view --steps {args.steps} --repeats {args.repeats}"
    )
    lines = live_view_table(runs, command)
    lines += ["", "What the live view adds to a tick, in isolation (ns, best of 5 x 100,000):", ""]
    lines += ["| " + " | ".join(cost) + " |", "| " + " | ".join("---" for _ in cost) + " |"]
    lines += ["| " + " | ".join(f"{v:.0f}" for v in cost.values()) + " |"]
    print("\n".join(lines))
    return 0


def _run(args) -> int:
    if args.hardware:
        return _run_hardware(args)
    if args.live_view:
        return _run_live_view(args)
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
    kind.add_argument(
        "--live-view",
        action="store_true",
        help="measure what `saurian hardware --meshcat` costs the loop instead: --repeats "
        "runs of `saurian hardware SCENARIO --emulate --steps N` (a CAN scenario, e.g. "
        "diagrams/hil_realtime.yaml) without the live view and as many with its page open in "
        "headless Chromium (off the loop's CPUs), in turn; run it on a quiet machine",
    )
    parser.set_defaults(func=_run_writing_markdown)
