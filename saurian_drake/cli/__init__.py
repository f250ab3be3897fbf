"""The `saurian` command line: one subcommand per job, one module per command.

Each command's module here has a `register(subparsers)` that adds its parser
and sets `func`, which reads the arguments, calls the experiments layer and
prints; all argparse is in this package. `main` turns the errors a user can
cause into one line on stderr and exit code 2: a bad argument (argparse, with
the `type=` checks of `arguments`), a bad scenario or output path
(SaurianError) or a file-system error.
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import sys
import textwrap
from pathlib import Path

from saurian_drake.cli import (
    bench,
    campaign,
    compare,
    diagram,
    gaits,
    hardware,
    poles,
    replay,
    report,
    simulate,
    stability,
    walk,
)
from saurian_drake.errors import SaurianError
from saurian_drake.model.jit import cache_dir

log = logging.getLogger("saurian")

# Modules that contribute subcommands, in the order `--help` lists them.
_COMMAND_MODULES = (
    walk,
    simulate,
    gaits,
    campaign,
    report,
    stability,
    poles,
    hardware,
    replay,
    compare,
    diagram,
    bench,
)


# ---- parsers ------------------------------------------------------------------


class ParagraphFormatter(argparse.HelpFormatter):
    """Wraps each paragraph of a description on its own and keeps "- " list
    items on their own lines (argparse's default joins them all)."""

    def _fill_text(self, text, width, indent):
        paragraphs = []
        for paragraph in re.split(r"\n\s*\n", text.strip()):
            items = re.split(r"\n\s*(?=- )", paragraph)
            paragraphs.append(
                "\n".join(
                    textwrap.fill(
                        " ".join(item.split()),
                        width,
                        initial_indent=indent,
                        subsequent_indent=indent + ("  " if item.lstrip().startswith("- ") else ""),
                    )
                    for item in items
                )
            )
        return "\n\n".join(paragraphs)


class _Parser(argparse.ArgumentParser):
    """Paragraphs kept in --help; a usage error is one line."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", ParagraphFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="saurian",
        description=(
            "Robust compound control (GPI + adaptive trajectory generation) of "
            "the Saurian five-link planar biped, on Drake."
        ),
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    subparsers.required = True
    for module in _COMMAND_MODULES:
        module.register(subparsers)
    return parser


def _os_error_line(error: OSError) -> str:
    """The error, naming $SAURIAN_CACHE_DIR when it is the cache that failed."""
    cache = cache_dir()
    filename = Path(error.filename) if isinstance(error.filename, str) else None
    if filename is None or not (filename == cache or filename.is_relative_to(cache)):
        return str(error)
    variable = os.environ.get("SAURIAN_CACHE_DIR")
    named = f"$SAURIAN_CACHE_DIR={variable}" if variable else f"{cache} (no $SAURIAN_CACHE_DIR)"
    return (
        f"the cache folder {named} cannot hold the compiled model "
        f"({error.strerror}: {error.filename}); set SAURIAN_CACHE_DIR to a folder you can write"
    )


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help (0) or a usage error (2), already printed
        return e.code
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at exit
        return code
    except SaurianError as e:
        print(f"saurian {args.command}: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader left (`saurian gaits --json | head`): stop quietly, as a
        # tool killed by SIGPIPE does, and keep Python from complaining when
        # it flushes stdout at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + 13
    except OSError as e:  # the file system refused (disk full, ...)
        if args.verbose:
            raise
        print(f"saurian {args.command}: error: {_os_error_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"saurian {args.command}: interrupted", file=sys.stderr)
        return 130
