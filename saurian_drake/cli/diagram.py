"""`saurian diagram`: the walking diagram of a scenario as SVG, PNG or PDF."""

import logging

from saurian_drake.cli.arguments import non_negative_int
from saurian_drake.errors import SaurianError, ScenarioError
from saurian_drake.experiments.outputs import check_output_file, write_file_atomically
from saurian_drake.experiments.pictures import PICTURE_FORMATS, diagram_picture, walking_diagram
from saurian_drake.systems.hardware.config import CanHardware
from saurian_drake.systems.scenario import load_scenario

log = logging.getLogger(__name__)


def _run(args) -> int:
    scenario = load_scenario(args.scenario)
    if args.hardware and not isinstance(scenario.station, CanHardware):
        raise ScenarioError(f"{args.scenario}: --hardware needs `station: !CanHardware {{...}}`")
    output = check_output_file(args.output)
    picture_format = output.suffix.lower().removeprefix(".")
    if picture_format not in PICTURE_FORMATS:
        raise SaurianError(
            f"--output {args.output}: the picture's format is its suffix, one of "
            f".{', .'.join(PICTURE_FORMATS)}"
        )
    try:
        # --hardware: the CAN station's diagram; else the scenario in simulation.
        diagram = walking_diagram(scenario if args.hardware else scenario.simulated())
    except ScenarioError as e:  # a field the diagram refused: name the file too
        raise ScenarioError(f"{args.scenario}: {e}") from None
    write_file_atomically(output, diagram_picture(diagram, picture_format, args.depth))
    log.info("wrote %s", output)
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "diagram",
        help="draw the walking diagram of a scenario (SVG, PNG or PDF)",
        description=(
            "Build the walking diagram of SCENARIO exactly as `saurian walk` "
            "does and render Drake's Graphviz description of it to SVG, PNG or "
            "PDF, as the output file's suffix says."
        ),
    )
    parser.add_argument("scenario", help="scenario YAML, e.g. diagrams/walk.yaml")
    parser.add_argument(
        "--output",
        required=True,
        metavar="FILE.svg",
        help="where to write the picture (.svg, .png or .pdf), e.g. diagrams/walking.svg",
    )
    parser.add_argument(
        "--hardware",
        action="store_true",
        help="draw the diagram on the CAN hardware branch of the station",
    )
    parser.add_argument(
        "--depth",
        type=non_negative_int,
        default=1,
        help="how many levels of subsystems to expand, 0 or more (default 1)",
    )
    parser.set_defaults(func=_run)
