"""The README's command table against the command line's parser: every
subcommand has a row, and every option string of it (and every positional
argument, by its metavar) appears in that row. `-h/--help`, which every
command takes, is said once above the table."""

import argparse
import re
from pathlib import Path

from saurian_drake.cli import build_parser

README = Path(__file__).resolve().parent.parent / "README.md"


def command_table() -> dict[str, str]:
    """The rows of the table under "## Commands", by subcommand name."""
    text = README.read_text()
    section = re.search(r"^## Commands\n(.*?)(?=^## )", text, flags=re.S | re.M)
    assert section, "README.md has no '## Commands' section"
    rows = {}
    for line in section.group(1).splitlines():
        match = re.match(r"\| `saurian ([a-z-]+)[^`]*` \|", line)
        if match:
            rows[match.group(1)] = line
    return rows, section.group(1)


def subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def mentions(text: str, word: str) -> bool:
    return re.search(rf"(?<![\w-]){re.escape(word)}(?![\w-])", text) is not None


def missing_from(row: str, parser: argparse.ArgumentParser) -> list[str]:
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        if action.option_strings:
            missing += [s for s in action.option_strings if not mentions(row, s)]
        else:  # a positional: its metavar, as usage prints it
            name = (action.metavar or action.dest).upper()
            if not mentions(row.upper(), name):
                missing.append(name)
    return missing


def test_every_subcommand_has_a_row():
    rows, _ = command_table()
    commands = list(subparsers(build_parser()))
    absent = [c for c in commands if c not in rows]
    assert not absent, f"README.md's command table has no row for: {', '.join(absent)}"
    extra = [c for c in rows if c not in commands]
    assert not extra, f"README.md's command table has rows for no command: {', '.join(extra)}"


def test_every_option_of_every_subcommand_is_in_its_row():
    rows, _ = command_table()
    missing = {
        name: missing_from(rows.get(name, ""), sub)
        for name, sub in subparsers(build_parser()).items()
    }
    missing = {name: options for name, options in missing.items() if options}
    assert not missing, "README.md's command table lacks: " + "; ".join(
        f"saurian {name}: {', '.join(options)}" for name, options in missing.items()
    )


def test_the_top_level_options_are_above_the_table():
    _, section = command_table()
    top = [
        s
        for a in build_parser()._actions
        if a.option_strings and not isinstance(a, argparse._HelpAction)
        for s in a.option_strings
    ]
    assert top and all(mentions(section, s) for s in top), top
    assert mentions(section, "-h/--help") or mentions(section, "--help")


def test_the_readme_begins_with_the_set_up_commands():
    blocks = re.findall(r"^```(\w*)\n(.*?)^```$", README.read_text(), flags=re.S | re.M)
    (lang1, first), (lang2, second) = blocks[:2]
    assert lang1 == lang2 == "sh"
    assert "python3 -m venv" in first and "pip install -e ." in first and "saurian walk" in first
    assert 'pip install -e ".[test]"' in second
    # The README's test command is the one CI runs.
    ci = (README.parent / ".ci" / "run").read_text()
    assert "python -m pytest -q" in second and "python -m pytest -q" in ci


def test_the_readme_fits_its_limit():
    assert len(README.read_text().splitlines()) <= 300
