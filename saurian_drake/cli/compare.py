"""`saurian compare`: two run folders side by side (e.g. a hardware run and its simulation)."""

import shlex
import sys

from saurian_drake.cli.arguments import positive_int
from saurian_drake.experiments.compare import OUTPUT_FILES, compare_runs, write_comparison
from saurian_drake.experiments.outputs import check_output_folder, staged_folder
from saurian_drake.experiments.runs import load_run


def _run(args) -> int:
    a = load_run(args.run_a, "RUN_A")
    b = load_run(args.run_b, "RUN_B")
    output = check_output_folder(args.output)
    comparison = compare_runs(a, b, steps=args.steps)
    command = shlex.join(["saurian", *sys.argv[1:]]) if sys.argv[1:2] == ["compare"] else None
    with staged_folder(output, OUTPUT_FILES) as staging:
        write_comparison(comparison, staging, command)
    la, lb = comparison.response_lag
    joints = next(d for d in comparison.differences if d.quantity.startswith("joint angle"))
    angles = [d.rms_difference for d in comparison.differences if d.quantity == joints.quantity]
    print(
        f"{a.label} vs {b.label}: {len(comparison.steps['step_length'][0])} steps paired; "
        f"joint angles differ by {max(angles):.4f} rad RMS at most; response lag of the "
        f"joints to the torques A {', '.join(f'{x:g}' for x in la.best_ms)} ms, "
        f"B {', '.join(f'{x:g}' for x in lb.best_ms)} ms. Results in {output}/compare.md"
    )
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "compare",
        help="two run folders side by side (a hardware run and its simulated walk, ...)",
        description=(
            "Lay run B beside run A (`saurian walk`'s or `saurian hardware`'s --output "
            "folders): joint angles, tracking errors, torques, step lengths and step "
            "speeds, the boom's hip height, on shared axes with each run labelled; a "
            "table of their differences (RMS per joint and quantity, SI units) and "
            "each run's response lag of the joints to the torques (the delay a real "
            "drive adds: one controller period). The time series are resampled onto "
            "a common time base over the time both runs cover; the steps are paired "
            "by number, so runs of different step counts need --steps. Writes "
            "compare.md, compare.json and the PNGs into the output folder. A folder "
            "that is not a run, or runs that cannot be paired, are refused in one "
            "line (exit 2)."
        ),
    )
    parser.add_argument("run_a", metavar="RUN_A", help="a run folder (with log.npz, metrics.json)")
    parser.add_argument("run_b", metavar="RUN_B", help="another run folder")
    parser.add_argument(
        "--output",
        default="results/compare",
        metavar="DIR",
        help="folder for compare.md and the figures (default: results/compare); a rerun "
        "replaces the files of the earlier comparison once all the new ones are written",
    )
    parser.add_argument(
        "--steps",
        type=positive_int,
        default=None,
        metavar="N",
        help="compare the first N steps of each (default: all; both runs must then "
        "have taken the same number)",
    )
    parser.set_defaults(func=_run)
