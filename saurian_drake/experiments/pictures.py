"""`saurian diagram`: pictures of the real diagrams, never drawn by hand.

The walking diagram of a scenario is built as `saurian walk` builds it, and
Drake's `GetGraphvizString` is rendered to SVG with Graphviz (pydot).
"""

import logging
import re

import pydot

from saurian_drake.cli.arguments import non_negative_int
from saurian_drake.errors import SaurianError, ScenarioError
from saurian_drake.experiments.outputs import check_output_file, write_file_atomically
from saurian_drake.systems.hardware.config import CanHardware
from saurian_drake.systems.scenario import load_scenario

log = logging.getLogger(__name__)


def walking_diagram(scenario):
    """The walking diagram of the world `scenario.station` declares."""
    from saurian_drake.experiments.walk import build_walking_diagram

    return build_walking_diagram(scenario).diagram


def _show_stages(dot: str) -> str:
    """Draws the compound controller's three blocks inside its box.

    They are one compiled pass per tick, not systems, so Drake's picture has
    only the controller's ports; the row added under its name lists the
    blocks of Fig. 12 in the order the tick runs them (`compound.STAGES`).
    """
    from saurian_drake.systems.control.compound import STAGES

    cells = '<TD BORDER="0">&#8594;</TD>'.join(
        f'<TD BORDER="1" BGCOLOR="#eef3fb">{name}<BR/><FONT POINT-SIZE="10">{where}</FONT></TD>'
        for name, where in STAGES
    )
    row = (
        f'<TR><TD COLSPAN="2"><TABLE BORDER="0" CELLSPACING="4"><TR>{cells}</TR></TABLE></TD></TR>'
    )
    return re.sub(
        r"(name=compound_controller\n</TD></TR>\n)", lambda m: m.group(1) + row + "\n", dot
    )


def diagram_svg(diagram, max_depth: int = 1) -> str:
    """The diagram as SVG text (subsystems as boxes with their ports)."""
    dot = _show_stages(diagram.GetGraphvizString(max_depth=max_depth))
    (graph,) = pydot.graph_from_dot_data(dot)
    try:
        return graph.create_svg().decode()
    except FileNotFoundError as e:  # no Graphviz `dot` on the PATH
        raise SaurianError(f"rendering needs Graphviz's `dot` program: {e}") from None


def system_and_port_names(diagram) -> set[str]:
    """Names a picture of the diagram must show: systems and their ports."""
    names = set()
    for system in diagram.GetSystems():
        names.add(system.get_name())
        for i in range(system.num_input_ports()):
            names.add(system.get_input_port(i).get_name())
        for i in range(system.num_output_ports()):
            names.add(system.get_output_port(i).get_name())
    return names


def _run(args) -> int:
    scenario = load_scenario(args.scenario)
    if args.hardware and not isinstance(scenario.station, CanHardware):
        raise ScenarioError(f"{args.scenario}: --hardware needs `station: !CanHardware {{...}}`")
    output = check_output_file(args.output)
    try:
        # --hardware: the CAN station's diagram; else the scenario in simulation.
        diagram = walking_diagram(scenario if args.hardware else scenario.simulated())
    except ScenarioError as e:  # a field the diagram refused: name the file too
        raise ScenarioError(f"{args.scenario}: {e}") from None
    write_file_atomically(output, diagram_svg(diagram, args.depth))
    log.info("wrote %s", output)
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "diagram",
        help="draw the walking diagram of a scenario as SVG",
        description=(
            "Build the walking diagram of SCENARIO exactly as `saurian walk` "
            "does and render Drake's Graphviz description of it to SVG."
        ),
    )
    parser.add_argument("scenario", help="scenario YAML, e.g. diagrams/walk.yaml")
    parser.add_argument(
        "--output",
        required=True,
        metavar="FILE.svg",
        help="where to write the picture, e.g. diagrams/walking.svg",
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
