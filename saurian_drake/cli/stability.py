"""`saurian stability`: the closed-loop Poincaré map of Sec. 4, per gait of the library."""

import json

from saurian_drake.experiments.gait_design import parse_step_lengths
from saurian_drake.experiments.stability import (
    ClosedLoopMap,
    check_step_lengths,
    format_table,
    library_stability,
    with_plant,
)
from saurian_drake.experiments.walk import DEFAULT_SCENARIO
from saurian_drake.systems.scenario import load_scenario


def _run(args) -> int:
    scenario = load_scenario(args.scenario)
    if args.plant:
        scenario = with_plant(scenario, args.plant)
    lengths = parse_step_lengths(args.step_lengths) if args.step_lengths is not None else None
    if lengths is not None:
        check_step_lengths(scenario, lengths)
    # A scenario the map cannot take is refused before any simulation.
    ClosedLoopMap.check(scenario)
    rows = library_stability(scenario, step_lengths=lengths, progress=True)
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print(format_table(rows, scenario.robot))
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "stability",
        help="the closed-loop Poincaré map of Sec. 4, per gait of the library",
        description="For each gait of the library: the δ² of its hybrid zero "
        "dynamics' restricted map, and the Jacobian Φ of the closed loop's "
        "Poincaré map in z⁻ = [η₁, Θ]⁻ (the station and the compound controller, "
        "one step from the guard to the next), with its eigenvalues, their "
        "uncertainty (the spread between two finite-difference step sizes plus "
        "the spread over the control tick's phase against the touchdown; an "
        "eigenvalue not above it prints as '< bound') and the fixed point. A "
        "gait whose step falls or has no fixed point is marked FAILS with the "
        "reason and the others are reported (exit 0). The scenario sets the "
        "plant, the controller and a constant hip force; the ground must be "
        "level and there may be no impulses. About 5 s a gait.",
    )
    parser.add_argument(
        "scenario",
        nargs="?",
        default=str(DEFAULT_SCENARIO),
        help="scenario YAML (default: diagrams/walk.yaml)",
    )
    parser.add_argument(
        "--plant",
        choices=("rigid", "contact"),
        help="the plant: the rigid model or the contact plant (default: the scenario's)",
    )
    parser.add_argument(
        "--step-lengths",
        metavar="LIST",
        help="only these gaits: start:stop:step (inclusive) or a comma list, m",
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help="print a JSON array, one object a gait (with `analysed`, and the "
        "`step_size_spread`, `phase_spread` and `phase_eigenvalues_abs` of each)",
    )
    parser.set_defaults(func=_run)
