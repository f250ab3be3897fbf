"""`saurian design-gaits` and `saurian gaits`: build and inspect the gait library."""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

from saurian_drake.cli.arguments import positive_float, positive_int
from saurian_drake.errors import SaurianError
from saurian_drake.experiments.gait_design import (
    SHIPPED_SETTINGS,
    design_and_save,
    format_table,
    parse_step_lengths,
)
from saurian_drake.experiments.gait_plots import PLOT_FILES, plot_library
from saurian_drake.experiments.outputs import check_output_file, check_output_folder, staged_folder
from saurian_drake.gaits.design import DesignSettings
from saurian_drake.gaits.library import (
    DEFAULT_LIBRARY,
    LIBRARIES,
    LIBRARY_PATH,
    PAPER_SPEED_MPS,
    library_path,
    read_library,
)
from saurian_drake.model.robot import FRICTION_COEFFICIENT, TORQUE_LIMIT_NM

log = logging.getLogger(__name__)

DEFAULT_STEP_LENGTHS = "0.13:0.20:0.01"
DEFAULT_OUTPUT = Path("results/gait_library.json")


def register(subparsers) -> None:
    design = subparsers.add_parser(
        "design-gaits",
        help="optimize the Bézier gait library and its surfaces (Sec. 5.1-5.2)",
        description="Designs one gait per step length with the zero dynamics as "
        "the behavioural constraint, checks each with the ODE zero dynamics, fits "
        "the q_d_aux(Θ, sl) surfaces and writes the library file: to --output "
        f"({DEFAULT_OUTPUT} by default; `saurian gaits --library FILE` shows it). "
        "The shipped libraries that the walks use (`efficient`, "
        "saurian_drake/data/gait_library.json, and `paper`, every gait at 0.42 m/s, "
        "saurian_drake/data/gait_library_paper.json) are replaced only with "
        "--update-shipped [NAME].",
    )
    target = design.add_mutually_exclusive_group()
    target.add_argument(
        "--output",
        type=Path,
        default=DEFAULT_OUTPUT,
        metavar="FILE.json",
        help=f"library file to write (default: {DEFAULT_OUTPUT})",
    )
    target.add_argument(
        "--update-shipped",
        nargs="?",
        const=DEFAULT_LIBRARY,
        choices=sorted(LIBRARIES),
        metavar="NAME",
        help="overwrite a shipped library instead, which the walks use: "
        f"{DEFAULT_LIBRARY} (the default, {LIBRARY_PATH.name}) or paper (designed "
        f"with --speed-target {PAPER_SPEED_MPS} --surface-degree 7)",
    )
    design.add_argument(
        "--degree", type=positive_int, help="Bézier degree M (default: DesignSettings.degree, 4)"
    )
    design.add_argument(
        "--step-lengths",
        default=DEFAULT_STEP_LENGTHS,
        help="start:stop:step (inclusive) or a comma list, m",
    )
    design.add_argument(
        "--speed-target",
        type=positive_float,
        metavar="MPS",
        help="average forward speed over a step, m/s, a constraint like the step length "
        "(where the constraints do not allow it, each gait takes the nearest they do); "
        "default: free, the least effort",
    )
    design.add_argument(
        "--surface-degree",
        type=positive_int,
        help="degree of the q_d_aux(Θ, sl) surfaces in Θ and in sl "
        "(default: DesignSettings.surface_degree, 4)",
    )
    design.add_argument(
        "--friction",
        type=positive_float,
        default=FRICTION_COEFFICIENT,
        help="friction coefficient μ",
    )
    design.add_argument(
        "--torque-limit",
        type=positive_float,
        default=TORQUE_LIMIT_NM,
        help="actuator limit, N·m",
    )
    design.set_defaults(func=design_gaits_command)

    show = subparsers.add_parser(
        "gaits",
        help="show the gait library",
        description="Prints the gait library's table, or its JSON, or draws it.",
    )
    show.add_argument(
        "--json",
        action="store_true",
        help="print the gaits as one JSON array, an object per gait",
    )
    show.add_argument("--plot", type=Path, metavar="DIR", help="draw the figures into DIR")
    show.add_argument(
        "--library",
        default=DEFAULT_LIBRARY,
        metavar="NAME|FILE.json",
        help=f"a shipped library ({', '.join(LIBRARIES)}; default {DEFAULT_LIBRARY}) "
        "or a library file",
    )
    show.set_defaults(func=gaits_command)


def design_gaits_command(args: argparse.Namespace) -> int:
    chosen = {"speed_target": args.speed_target, "surface_degree": args.surface_degree}
    if args.update_shipped is not None:
        shipped = SHIPPED_SETTINGS[args.update_shipped]
        for name, value in chosen.items():
            if value is not None and value != shipped[name]:
                option = "--" + name.replace("_", "-")
                raise SaurianError(
                    f"--update-shipped {args.update_shipped}: that library is designed with "
                    f"{option} {shipped[name]}, not {value}"
                )
        chosen = shipped
    settings = DesignSettings(
        degree=args.degree or DesignSettings.degree,
        friction_coefficient=args.friction,
        torque_limit_Nm=args.torque_limit,
        speed_target_mps=chosen["speed_target"],
        surface_degree=chosen["surface_degree"] or DesignSettings.surface_degree,
    )
    step_lengths = parse_step_lengths(args.step_lengths)
    shipped_path = None if args.update_shipped is None else LIBRARIES[args.update_shipped]
    output = check_output_file(shipped_path or args.output)
    start = time.perf_counter()
    library, path = design_and_save(step_lengths, settings, output)
    wall = time.perf_counter() - start
    log.info("wrote %s (%.1f kB)", path, path.stat().st_size / 1e3)
    print(format_table(library))
    print(f"design wall time: {wall:.1f} s")
    if args.update_shipped is None:
        log.info("the walks still use the shipped libraries (--update-shipped [NAME] replaces one)")
    return 0


def gaits_command(args: argparse.Namespace) -> int:
    path = library_path(args.library)
    if args.library not in LIBRARIES and not path.is_file():
        raise SaurianError(
            f"--library {args.library!r}: neither a shipped library "
            f"({', '.join(LIBRARIES)}) nor a file"
        )
    library = read_library(path)
    if args.plot is not None:
        check_output_folder(args.plot, "--plot")
    if args.json:
        print(json.dumps([g.to_json() for g in library.gaits], indent=1))
    else:
        print(format_table(library))
    if args.plot is not None:
        with staged_folder(args.plot, PLOT_FILES) as staging:
            plot_library(library, staging)
        for name in PLOT_FILES:
            log.info("wrote %s", args.plot / name)
    return 0
