"""`saurian simulate`: the station with zero torque or with the joints held."""

import logging

from saurian_drake.cli.arguments import positive_float
from saurian_drake.experiments.simulate import simulate, summary
from saurian_drake.systems.scenario import load_scenario

log = logging.getLogger(__name__)


def _run(args) -> int:
    scenario = load_scenario(args.scenario)
    if args.limp:
        scenario.joint_hold = None
    log.info("simulating %s for %.2f s", args.scenario, args.duration or scenario.duration_s)
    tape = simulate(scenario=scenario, duration_s=args.duration)
    print(summary(tape))
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "simulate",
        help="run a scenario with zero torque or with the joints held",
        description=(
            "Simulate the station on the scenario's terrain from its initial "
            "state, open loop (zero torque) or with the joints held at a "
            "posture by a saturated PD (the scenario's joint_hold), and print "
            "a summary: simulated and wall time (the real-time factor), final "
            "pose, final foot forces, deepest penetration and the non-foot "
            "bodies on the ground."
        ),
    )
    parser.add_argument("scenario", help="scenario YAML file, e.g. diagrams/drop.yaml")
    parser.add_argument(
        "--duration",
        type=positive_float,
        default=None,
        metavar="S",
        help="simulated time in seconds (default: the scenario's duration_s)",
    )
    parser.add_argument(
        "--limp",
        action="store_true",
        help="ignore the scenario's joint_hold and apply zero torque",
    )
    parser.set_defaults(func=_run)
