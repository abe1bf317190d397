"""Help that teaches: every command's ``--help`` ends with examples and its exit codes."""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence

EXIT_CODES: Mapping[int, str] = {0: "ok", 1: "runtime failure", 2: "bad input (config, file, arguments)"}


def epilog(examples: Sequence[str], exit_codes: Mapping[int, str] = EXIT_CODES, notes: str = "") -> str:
    """The text after the options: ``notes``, then ``examples:`` and ``exit codes:`` blocks."""
    lines = [notes.rstrip(), ""] if notes else []
    lines += ["examples:", *(f"  {example}" for example in examples), "", "exit codes:"]
    lines += [f"  {code}  {meaning}" for code, meaning in sorted(exit_codes.items())]
    return "\n".join(lines)


def add_command(
    sub: argparse._SubParsersAction[argparse.ArgumentParser],
    name: str,
    help_text: str,
    *,
    examples: Sequence[str],
    exit_codes: Mapping[int, str] = EXIT_CODES,
    notes: str = "",
) -> argparse.ArgumentParser:
    """``sub.add_parser(name)`` with the one-line help as description and the examples epilog."""
    return sub.add_parser(
        name,
        help=help_text,
        description=help_text[:1].upper() + help_text[1:] + ".",
        epilog=epilog(examples, exit_codes, notes),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
