"""`saurian poles`: the GPI's sampled loop for a scenario, its poles against the design."""

import json

from saurian_drake.experiments.poles import format_pole_table, pole_rows
from saurian_drake.experiments.walk import DEFAULT_SCENARIO
from saurian_drake.systems.scenario import load_scenario


def _run(args) -> int:
    scenario = load_scenario(args.scenario)
    rows = pole_rows(scenario)
    print(json.dumps(rows, indent=1) if args.json else format_pole_table(scenario, rows))
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "poles",
        help="the GPI's sampled loop: its poles against the roots it is designed for",
        description="For the scenario's controller.roots and period: the poles of "
        "one joint's sampled loop (the compiled compensator on the error chain "
        "ë = c, integrated exactly over each period) at the loop delay of the "
        "scenario's station (and, on a CAN scenario, of its simulation), for the "
        "sampled design and for the paper's continuous gains run by forward Euler, "
        "and for the sampled design run at one period more or less of delay than "
        "it was made for. Instant: no simulation.",
    )
    parser.add_argument(
        "scenario",
        nargs="?",
        default=str(DEFAULT_SCENARIO),
        help="scenario YAML (default: diagrams/walk.yaml)",
    )
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    parser.set_defaults(func=_run)
