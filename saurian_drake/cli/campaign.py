"""`saurian campaign`: sweep or bisect scenario fields for the robustness limits."""

from pathlib import Path

from saurian_drake.cli.arguments import positive_int
from saurian_drake.experiments import campaign
from saurian_drake.experiments.campaign import CAMPAIGN_FILES, Engine, run_campaign, write_campaign
from saurian_drake.experiments.outputs import check_output_folder, staged_folder


def _run(args) -> int:
    check_output_folder(args.output)
    engine = Engine(workers=args.workers, scheduler=args.scheduler, in_process=args.in_process)
    try:
        results = run_campaign(Path(args.spec), engine)
    finally:
        engine.close()
    output = Path(args.output)
    with staged_folder(output, CAMPAIGN_FILES) as staging:
        write_campaign(results, staging)
    nominal = (
        "the nominal walk to round-off: its fields changed nothing "
        f"in {results['steps']} steps; more steps may reach them"
    )
    for limit in results["limits"]:
        if limit["no_effect"]:
            print(
                f"{limit['label']}: no effect up to {limit['largest_passing']:g} "
                f"(the walk at it is {nominal})"
            )
            continue
        bound = (
            "beyond the search"
            if limit["beyond_search"]
            else f"fails at {limit['first_failing']:g}"
        )
        print(f"{limit['label']}: passes up to {limit['largest_passing']:g} ({bound})")
    for sweep in results["sweep_summary"]:
        marks = " ".join(
            f"{v:g}:{'pass' if ok else 'FAIL'}" for v, ok in zip(sweep["values"], sweep["passed"])
        )
        if sweep["no_effect"]:
            print(f"{sweep['label']}: no effect ({marks}; every run is {nominal})")
            continue
        print(f"{sweep['label']}: {sweep['pass_fraction']:.0%} pass ({marks})")
    rho = results["ultimate_bound_rho"]
    print(f"ultimate bound ρ = {rho:.4f}" if rho is not None else "ultimate bound ρ: no run passed")
    print(f"results in {output}/")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "campaign",
        help="sweep or bisect scenario fields for the robustness limits",
        description=campaign.__doc__.split("\n\n", 1)[1],
    )
    parser.add_argument(
        "spec", help="campaign spec YAML, e.g. diagrams/campaigns/limits.yaml (see that folder)"
    )
    parser.add_argument(
        "--output",
        default="results/campaign",
        metavar="DIR",
        help="folder for results.csv, results.json, envelope.png",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="local worker processes (default: one per core)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="run on this Dask distributed scheduler instead",
    )
    parser.add_argument(
        "--in-process",
        action="store_true",
        help="run every walk in this process, one after another",
    )
    parser.set_defaults(func=_run)
