"""A YAML document as plain values plus the line of every key: what the config layer validates.

:mod:`supervisor.files.yaml_reader` reads a file into a :class:`YamlDocument`; the config layer
takes it from there (:mod:`supervisor.config.validation`, :mod:`supervisor.config.messages`) and
never opens a file itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

Loc = tuple[str | int, ...]
# YAML path -> (file shown in messages, 1-based line)
Origins = dict[Loc, tuple[str, int]]


@dataclass(frozen=True)
class YamlDocument:
    """A YAML file as plain Python values plus the line of every key and list item."""

    source: str  # the file as shown in messages
    data: Any
    lines: Mapping[Loc, int] = field(default_factory=dict)

    def origins(self, under: Loc = ()) -> Origins:
        """Lines of the keys below ``under``, re-rooted there, tagged with this file."""
        n = len(under)
        return {loc[n:]: (self.source, line) for loc, line in self.lines.items() if loc[:n] == under}


def format_loc(loc: Loc) -> str:
    """``('steps', 3, 'hand')`` → ``steps[3].hand``; the empty path is ``(top level)``."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"
