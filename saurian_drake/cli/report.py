"""`saurian report`: every experiment of Sec. 6 against the paper, one page."""

import json
import time
from pathlib import Path

from saurian_drake.cli.arguments import positive_int
from saurian_drake.errors import ScenarioError
from saurian_drake.experiments import report
from saurian_drake.experiments.outputs import check_output_folder, staged_folder
from saurian_drake.experiments.report import (
    DEFAULT_LIBRARY,
    EXPERIMENTS,
    LIBRARIES,
    earlier_summaries,
    failed_experiments,
    library_label,
    run_experiments,
    summary_file,
    write_report,
)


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
    library = args.library
    if library not in LIBRARIES and not Path(library).is_file():
        raise ScenarioError(
            f"--library {library!r}: neither a shipped library ({', '.join(LIBRARIES)}) "
            "nor a library file"
        )
    output = Path(args.output)
    # The other libraries' results from earlier runs into this folder.
    others = earlier_summaries(output, library)
    runs = run_experiments(library, workers=args.workers)
    names = ("report.md", "report.html", summary_file(library))
    with staged_folder(output, names) as staging:
        write_report(
            runs, staging, time.perf_counter() - start, campaigns, library=library, others=others
        )
    page = output / "report.html"
    failed = failed_experiments(runs)
    print(
        f"{len(EXPERIMENTS) - len(failed)} of {len(EXPERIMENTS)} experiments pass "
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
        "--library",
        default=DEFAULT_LIBRARY,
        metavar="NAME|FILE.json",
        help=f"the gait library every experiment walks on: {', '.join(LIBRARIES)} "
        f"(default {DEFAULT_LIBRARY}) or a library file",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="worker processes (default: one per core; 1 runs in this process)",
    )
    parser.set_defaults(func=_run)
