"""Read a YAML file safely, keeping the file and line of every key and list item.

The YAML is read with ruamel.yaml's *safe* composer (YAML 1.2, no object construction) and turned
into plain Python values by our own builder, which records the line of every key (ruamel's safe
loader keeps none) and collects every structural error (duplicate keys, tags, complex keys) at
once. :mod:`supervisor.config.messages` turns validation errors into ``FILE:LINE: path: message``
with these lines. The document (:class:`~supervisor.config.document.YamlDocument`) is all the
config layer sees: reading and parsing stay here, at the edge. Setup-path only.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

from ruamel.yaml import YAML
from ruamel.yaml.error import MarkedYAMLError, ReusedAnchorWarning, YAMLError
from ruamel.yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode
from ruamel.yaml.reader import ReaderError

from supervisor.config.document import Loc, YamlDocument, format_loc
from supervisor.errors import ConfigError
from supervisor.files.bounded_read import read_text_bounded

_PLAIN_COLLECTIONS = ("tag:yaml.org,2002:map", "tag:yaml.org,2002:seq")
_MAX_DEPTH = 64  # deeper than any config; stops alias loops (a: &a [*a])
# parser work: ~40 µs a token in ruamel's pure-Python parser, so at most ~0.4 s; default.yaml
# has about 1000. 254 KB of nested empty flow sequences (127 000 tokens) once took 10 s of CPU.
MAX_YAML_TOKENS = 10_000
# values after alias expansion: default.yaml has ~400. Counting expanded values, not only depth,
# is what stops a "billion laughs" (nine levels of ten-fold aliases: 535 bytes, 10⁹ values)
MAX_VALUES = 10_000


def display_path(path: Path | str) -> str:
    """``path`` relative to the working directory when it lies below it (shorter messages)."""
    p = Path(path)
    try:
        return str(p.resolve().relative_to(Path.cwd()))
    except (ValueError, OSError, RuntimeError):  # RuntimeError: a symlink loop (Python 3.11)
        return str(p)


def load_yaml_with_lines(path: Path | str) -> YamlDocument:
    """Read one YAML file safely, keeping the line of every key.

    Args:
        path: the file to read.

    Returns:
        The document; ``data`` is made of dict, list, str, int, float, bool and None.

    Raises:
        ConfigError: the file is missing, unreadable, not UTF-8, empty, not valid YAML, has a
            duplicate key, an unsupported tag or a non-scalar key.
    """
    source = display_path(path)
    return parse_yaml_with_lines(read_text_bounded(path, source), source)


def parse_yaml_with_lines(text: str, source: str) -> YamlDocument:
    """YAML text → a document with the line of every key (``source`` names it in messages).

    Raises:
        ConfigError: as :func:`load_yaml_with_lines`, for everything after reading the file.
    """
    heavy = _first_line_over_work(text, MAX_YAML_TOKENS)
    if heavy is not None:  # before parsing: the pure-Python parser costs ~40 µs per token
        raise ConfigError([f"{source}:{heavy}: more YAML than a config has (over {MAX_YAML_TOKENS} tokens; "
                           "config/default.yaml, every setting with comments, has about 1000)"])
    deep = _first_line_nested_deeper(text, _MAX_DEPTH)
    if deep is not None:  # before composing: ruamel's composer recurses once per level
        raise ConfigError([f"{source}:{deep}: (flow collection): nested deeper than {_MAX_DEPTH} levels"])

    yaml = YAML(typ="safe", pure=True)
    try:
        with warnings.catch_warnings():  # a reused anchor is valid YAML, not a warning to print
            warnings.simplefilter("ignore", ReusedAnchorWarning)
            root = yaml.compose(text)
    except MarkedYAMLError as exc:
        raise ConfigError([_syntax_message(source, exc)]) from None
    except ReaderError as exc:  # a control character: the reader knows only its offset
        line = text.count("\n", 0, max(0, int(exc.position))) + 1
        code = exc.character if isinstance(exc.character, int) else ord(str(exc.character)[:1] or "\0")
        raise ConfigError([f"{source}:{line}: YAML syntax error: control character U+{code:04X} is not "
                           "allowed in YAML (tabs and newlines are)"]) from None
    except YAMLError as exc:
        raise ConfigError([f"{source}: YAML syntax error: {exc}"]) from None
    except RecursionError:  # block nesting beyond the interpreter's stack
        raise ConfigError([f"{source}: nested deeper than {_MAX_DEPTH} levels"]) from None
    if root is None:
        raise ConfigError([f"{source}:1: the file is empty (expected a mapping)"])

    builder = _Builder(source, yaml)
    data = builder.build(root, (), 0)
    if builder.errors:
        raise ConfigError(builder.errors)
    return YamlDocument(source, data, builder.lines)


def _first_line_over_work(text: str, limit: int) -> int | None:
    """The line where an upper estimate of the parser's tokens first passes ``limit``.

    A line of YAML is at most a handful of tokens (key, value, their indicators) plus two per
    flow indicator (``[``, ``]``, ``{``, ``}``, ``,`` and the scalar beside it). Counted with
    ``str.count`` (C speed): 256 KiB are judged in milliseconds, before the parser sees them.
    """
    total = 0
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.lstrip()
        if not stripped or stripped.startswith("#"):
            continue
        total += 4 + 2 * sum(line.count(c) for c in "[]{},")
        if total > limit:
            return number
    return None


def _first_line_nested_deeper(text: str, limit: int) -> int | None:
    """The line where flow brackets (``[``, ``{``) outside quotes first nest deeper than ``limit``."""
    depth = 0
    line = 1
    quote = ""
    for char in text:
        if char == "\n":
            line += 1
            if quote == "'":  # a single-quoted scalar may span lines; double too, but rarely
                continue
        if quote:
            if char == quote:
                quote = ""
        elif char in "'\"":
            quote = char
        elif char == "#":
            quote = "\n"  # a comment runs to the end of the line
        elif char in "[{":
            depth += 1
            if depth > limit:
                return line
        elif char in "]}":
            depth = max(0, depth - 1)
    return None


def _syntax_message(source: str, exc: MarkedYAMLError) -> str:
    mark = exc.problem_mark or exc.context_mark
    line = f"{mark.line + 1}:" if mark is not None else ""
    what = " ".join(str(p) for p in (exc.context, exc.problem) if p)
    return f"{source}:{line} YAML syntax error: {what or exc}"


class _Builder:
    """Node tree → plain values, recording lines and collecting every structural error."""

    def __init__(self, source: str, yaml: YAML) -> None:
        self.source = source
        self.constructor = yaml.constructor
        self.lines: dict[Loc, int] = {}
        self.errors: list[str] = []
        self._values = 0

    def _error(self, node: Node, loc: Loc, message: str) -> None:
        self.errors.append(f"{self.source}:{node.start_mark.line + 1}: {format_loc(loc)}: {message}")

    def build(self, node: Node, loc: Loc, depth: int) -> Any:
        self._values += 1
        if self._values > MAX_VALUES:  # from here on every call returns at once
            if self._values == MAX_VALUES + 1:
                self._error(node, loc, f"aliases expand to more than {MAX_VALUES} values (an alias bomb?)")
            return None
        self.lines.setdefault(loc, node.start_mark.line + 1)
        if depth > _MAX_DEPTH:
            self._error(node, loc, f"nested deeper than {_MAX_DEPTH} levels (alias loop?)")
            return None
        if isinstance(node, MappingNode | SequenceNode) and node.tag not in _PLAIN_COLLECTIONS:
            self._error(node, loc, f"unsupported YAML tag '{node.tag}'")
            return None
        if isinstance(node, MappingNode):
            return self._mapping(node, loc, depth)
        if isinstance(node, SequenceNode):
            return [self.build(item, (*loc, i), depth + 1) for i, item in enumerate(node.value)]
        return self._scalar(node, loc)

    def _mapping(self, node: MappingNode, loc: Loc, depth: int) -> dict[Any, Any]:
        out: dict[Any, Any] = {}
        first_line: dict[Any, int] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, ScalarNode) or str(key_node.tag).endswith(":merge"):
                self._error(key_node, loc, "keys must be plain scalars (no merge keys or complex keys)")
                continue
            key = self._scalar(key_node, loc)
            line = key_node.start_mark.line + 1
            if not isinstance(key, str | int) or isinstance(key, bool):
                self._error(key_node, loc, f"unsupported key {key!r} (keys are names)")
                continue
            if key in first_line:
                first = first_line[key]
                self._error(key_node, (*loc, key), f"duplicate key '{key}' (first given at line {first})")
                continue
            first_line[key] = line
            self.lines[(*loc, key)] = line
            out[key] = self.build(value_node, (*loc, key), depth + 1)
        return out

    def _scalar(self, node: Node, loc: Loc) -> Any:
        try:
            value = self.constructor.construct_object(node, deep=True)
        except YAMLError:
            self._error(node, loc, f"unsupported YAML tag '{node.tag}'")
            return None
        except (ValueError, OverflowError, TypeError) as exc:  # 2024-13-45, 5000 digits, ...
            self._error(node, loc, f"cannot read {_excerpt(node)}: {_reason(exc)}")
            return None
        if isinstance(value, str) and "\x00" in value:
            self._error(node, loc, "contains a NUL byte")
            return None
        return value


def _excerpt(node: Node) -> str:
    text = str(getattr(node, "value", ""))
    return repr(text if len(text) <= 24 else text[:20] + "...")


def _reason(exc: Exception) -> str:
    text = str(exc)
    if "digits" in text and "integer" in text:
        return "an integer with more than 4300 digits"
    return text.split(";", maxsplit=1)[0] or type(exc).__name__
