"""The `saurian` command line: one subcommand per job.

Each job's module has a `register(subparsers)` that adds its parser and sets
`func`; `main` turns the errors a user can cause into one line on stderr.
"""

from __future__ import annotations

import argparse
import logging
import sys

from saurian_drake.errors import SaurianError

log = logging.getLogger("saurian")

# Modules that contribute subcommands, in the order `--help` lists them.
_COMMAND_MODULES = (
    "saurian_drake.walk",
    "saurian_drake.simulate",
    "saurian_drake.gaits.commands",
    "saurian_drake.campaign",
    "saurian_drake.report",
    "saurian_drake.hardware.commands",
    "saurian_drake.pictures",
    "saurian_drake.bench",
)


def build_parser() -> argparse.ArgumentParser:
    import importlib

    parser = argparse.ArgumentParser(
        prog="saurian",
        description=(
            "Robust compound control (GPI + adaptive trajectory generation) of "
            "the Saurian five-link planar biped, on Drake."
        ),
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in _COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(args.func(args) or 0)
    except SaurianError as e:
        print(f"saurian {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"saurian {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
