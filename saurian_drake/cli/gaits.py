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
    default_step_lengths,
    design_and_save,
    format_table,
    parse_step_lengths,
    shipped_settings,
)
from saurian_drake.experiments.gait_plots import PLOT_FILES, plot_library
from saurian_drake.experiments.outputs import check_output_file, check_output_folder, staged_folder
from saurian_drake.gaits.design import DesignSettings
from saurian_drake.gaits.library import library_path, read_library
from saurian_drake.model.resources import shipped_robots
from saurian_drake.model.robot import DEFAULT_ROBOT, load_robot

log = logging.getLogger(__name__)

DEFAULT_OUTPUT = Path("results/gait_library.json")


def register(subparsers) -> None:
    design = subparsers.add_parser(
        "design-gaits",
        help="optimize the Bézier gait library and its surfaces (Sec. 5.1-5.2)",
        description="Designs one gait per step length with the zero dynamics as "
        "the behavioural constraint, checks each with the ODE zero dynamics, fits "
        "the q_d_aux(Θ, sl) surfaces and writes the library file: to --output "
        f"({DEFAULT_OUTPUT} by default; `saurian gaits --library FILE` shows it). "
        "The robot's shipped libraries, which its walks use (in its folder, named "
        "in its robot file: Saurian's `efficient` and `paper`, RABBIT's `rabbit`), are "
        "replaced only with --update-shipped [NAME]; the robot file also gives the "
        "bounds of the design (eqs. 46-54) and the range of step lengths.",
    )
    design.add_argument(
        "--robot",
        default=DEFAULT_ROBOT,
        metavar="NAME|FOLDER",
        help=f"the robot: a shipped one ({', '.join(shipped_robots())}; default "
        f"{DEFAULT_ROBOT}) or a robot folder",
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
        const="",
        metavar="NAME",
        help="overwrite one of the robot's shipped libraries instead, which its walks use "
        "(default: the one they walk on), designed with the speed target and surface "
        "degree its robot file gives",
    )
    design.add_argument(
        "--degree", type=positive_int, help="Bézier degree M (default: DesignSettings.degree, 4)"
    )
    design.add_argument(
        "--step-lengths",
        help="start:stop:step (inclusive) or a comma list, m (default: the robot file's "
        f"range, {default_step_lengths()} for {DEFAULT_ROBOT})",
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
        help="friction coefficient μ (default: the robot file's)",
    )
    design.add_argument(
        "--torque-limit",
        type=positive_float,
        help="actuator limit, N·m (default: the robot file's)",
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
        "--robot",
        default=DEFAULT_ROBOT,
        metavar="NAME|FOLDER",
        help=f"the robot whose libraries --library names (default {DEFAULT_ROBOT})",
    )
    show.add_argument(
        "--library",
        metavar="NAME|FILE.json",
        help="one of the robot's libraries (default: the one its walks use) or a library file",
    )
    show.set_defaults(func=gaits_command)


def design_gaits_command(args: argparse.Namespace) -> int:
    robot = load_robot(args.robot)
    chosen = {"speed_target": args.speed_target, "surface_degree": args.surface_degree}
    shipped_path = None
    if args.update_shipped is not None:
        args.update_shipped = args.update_shipped or robot.file.walk.library
        if args.update_shipped not in robot.library_names:
            raise SaurianError(
                f"--update-shipped {args.update_shipped!r}: {robot.name} has the libraries "
                f"{', '.join(robot.library_names)}"
            )
        shipped_path = robot.library_path(args.update_shipped)
        shipped = shipped_settings(robot)[args.update_shipped]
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
        robot=args.robot,
    )
    step_lengths = parse_step_lengths(args.step_lengths or default_step_lengths(robot))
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
    robot = load_robot(args.robot)
    path = library_path(args.library, robot)
    if not path.is_file():
        raise SaurianError(
            f"--library {args.library!r}: neither one of {robot.name}'s libraries "
            f"({', '.join(robot.library_names)}) nor a file"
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
