"""Pictures of the real diagrams, never drawn by hand (`saurian diagram`).

The walking diagram of a scenario is built as `saurian walk` builds it, and
Drake's `GetGraphvizString` is rendered to SVG with Graphviz (pydot).
"""

import re

import pydot

from saurian_drake.errors import SaurianError
from saurian_drake.experiments.walk import build_walking_diagram
from saurian_drake.systems.control.compound import STAGES


def walking_diagram(scenario):
    """The walking diagram of the world `scenario.station` declares."""
    return build_walking_diagram(scenario).diagram


def _show_stages(dot: str) -> str:
    """Draws the compound controller's three blocks inside its box.

    They are one compiled pass per tick, not systems, so Drake's picture has
    only the controller's ports; the row added under its name lists the
    blocks of Fig. 12 in the order the tick runs them (`compound.STAGES`).
    """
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


# The pictures Graphviz renders, by the output file's suffix.
PICTURE_FORMATS = ("svg", "png", "pdf")


def diagram_picture(diagram, picture_format: str = "svg", max_depth: int = 1) -> bytes:
    """The diagram rendered by Graphviz as `picture_format` (one of
    PICTURE_FORMATS; subsystems as boxes with their ports)."""
    if picture_format not in PICTURE_FORMATS:
        raise SaurianError(
            f"cannot draw a .{picture_format} picture: use one of .{', .'.join(PICTURE_FORMATS)}"
        )
    dot = _show_stages(diagram.GetGraphvizString(max_depth=max_depth))
    (graph,) = pydot.graph_from_dot_data(dot)
    try:
        return graph.create(format=picture_format)
    except FileNotFoundError as e:  # no Graphviz `dot` on the PATH
        raise SaurianError(f"rendering needs Graphviz's `dot` program: {e}") from None


def diagram_svg(diagram, max_depth: int = 1) -> str:
    """The diagram as SVG text (subsystems as boxes with their ports)."""
    return diagram_picture(diagram, "svg", max_depth).decode()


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
