"""The README's command table against the command line itself: every option a subcommand takes is in its row (or
rows), and every option a row names is one the subcommand takes, so that the docs keep matching the code."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from rv_rig.cli import build_parser

README = Path(__file__).resolve().parent.parent / "README.md"
# options every subcommand has, or that have a row of their own (--set: modes|statics|simulate|run)
COMMON = {"--help", "--json", "--set"}


def _subcommands(parser: argparse.ArgumentParser, prefix: str = "") -> dict[str, set[str]]:
    """Each subcommand's name (a nested one's with its parent's: 'a b') -> its long options."""
    out: dict[str, set[str]] = {}
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        return {prefix.strip(): {o for a in parser._actions for o in a.option_strings if o.startswith("--")}}
    for name, sub in subs[0].choices.items():
        out.update(_subcommands(sub, f"{prefix} {name}"))
    return out


def _rows() -> list[tuple[set[str], set[str]]]:
    """Each command-table row's first cell: the subcommands it names, the options it names."""
    rows = []
    for line in README.read_text(encoding="utf-8").splitlines():
        if line.startswith("| `rv-rig "):
            cell = line.split("` |")[0]
            names = set(re.findall(r"rv-rig ([a-z]+)", cell))
            rows.append((names, set(re.findall(r"--[a-z][a-z0-9-]*[a-z0-9]", cell))))
    return rows


def test_every_option_of_every_subcommand_is_in_its_readme_row_and_no_row_names_one_it_lacks():
    commands = _subcommands(build_parser())
    rows = _rows()
    named = set().union(*(names for names, _ in rows))
    assert set(commands) - named == set(), "subcommands with no README row"
    for cmd, options in commands.items():
        documented = set().union(*(flags for names, flags in rows if cmd in names))
        assert options - COMMON - documented == set(), f"rv-rig {cmd}: options missing from its README row(s)"
    for names, flags in rows:
        taken = set().union(*(commands[n] for n in names if n in commands))
        assert flags - taken == set(), f"README row of {sorted(names)} names options the command does not take"
