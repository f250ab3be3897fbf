"""`saurian report`: every experiment of Sec. 6 against the paper, one page."""

import json
import time
from pathlib import Path

from saurian_drake.cli.arguments import positive_int
from saurian_drake.errors import ScenarioError
from saurian_drake.experiments import report
from saurian_drake.experiments.outputs import check_output_folder, staged_folder
from saurian_drake.experiments.report import (
    earlier_summaries,
    failed_experiments,
    library_label,
    page_name,
    run_experiments,
    summary_file,
    write_report,
)
from saurian_drake.model.resources import shipped_robots
from saurian_drake.model.robot import DEFAULT_ROBOT, load_robot


def _run(args) -> int:
    check_output_folder(args.output)
    start = time.perf_counter()
    campaigns = []
    for folder in args.campaign or []:
        path = Path(folder) / "results.json"
        if not path.is_file():
            raise ScenarioError(
                f"--campaign {folder}: no results.json there (run saurian campaign)"
            )
        campaigns.append(json.loads(path.read_text()))
    robot = load_robot(args.robot)
    library = args.library or robot.file.walk.library
    if library not in robot.library_names and not Path(library).is_file():
        raise ScenarioError(
            f"--library {library!r}: neither one of {robot.name}'s libraries "
            f"({', '.join(robot.library_names)}) nor a library file"
        )
    output = Path(args.output)
    # The other libraries' results from earlier runs into this folder.
    others = earlier_summaries(output, library)
    runs = run_experiments(library, workers=args.workers, robot=args.robot)
    page_file = page_name(args.robot)
    names = (f"{page_file}.md", f"{page_file}.html", summary_file(library))
    with staged_folder(output, names) as staging:
        write_report(
            runs,
            staging,
            time.perf_counter() - start,
            campaigns,
            library=library,
            others=others,
            robot=args.robot,
        )
    page = output / f"{page_file}.html"
    failed = failed_experiments(runs)
    print(
        f"{len(runs) - len(failed)} of {len(runs)} experiments pass for {robot.name} "
        f"on the {library_label(library)} library"
        + (f" (failing: {', '.join(failed)})" if failed else "")
        + f"; report in {page}"
    )
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "report",
        help="run every experiment of Sec. 6 and write one page against the paper",
        description=report.__doc__.split("\n\n", 1)[1],
    )
    parser.add_argument(
        "--output",
        default="results/report",
        metavar="DIR",
        help="folder for report.md, report.html and the figures",
    )
    parser.add_argument(
        "--campaign",
        action="append",
        metavar="DIR",
        help="a `saurian campaign` output folder whose limits the report lists (repeatable)",
    )
    parser.add_argument(
        "--robot",
        default=DEFAULT_ROBOT,
        metavar="NAME",
        help=f"whose experiments ({', '.join(shipped_robots())}; default {DEFAULT_ROBOT}): "
        "another robot's are diagrams/NAME/*.yaml, its page report_NAME.html",
    )
    parser.add_argument(
        "--library",
        metavar="NAME|FILE.json",
        help="the gait library every experiment walks on: one of the robot's (default: "
        "its walks' own; Saurian's efficient or paper) or a library file",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="worker processes (default: one per core; 1 runs in this process)",
    )
    parser.set_defaults(func=_run)
