"""YAML → validated :class:`SupervisorConfig`, with every error naming file, line and YAML path.

The YAML is read with ruamel.yaml's *safe* composer (YAML 1.2, no object construction) and turned
into plain Python values while recording the line of every key, so that a pydantic error at
``('gestures', 'fist', 'action')`` becomes::

    config/default.yaml:42: gestures.fist.action: unknown action 'hom' (expected one of: estop, ...)

Other YAML files (scenarios) reuse :func:`load_yaml_with_lines` and :func:`validation_messages`.
Setup-path only: nothing here runs in the control tick.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError
from ruamel.yaml import YAML
from ruamel.yaml.error import MarkedYAMLError, YAMLError
from ruamel.yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from supervisor.config.control import twist_limit_errors
from supervisor.config.gestures import Twist
from supervisor.config.schema import SupervisorConfig, cross_section_errors
from supervisor.errors import ConfigError

Loc = tuple[str | int, ...]
# YAML path -> (file shown in messages, 1-based line)
Origins = dict[Loc, tuple[str, int]]

_PLAIN_COLLECTIONS = ("tag:yaml.org,2002:map", "tag:yaml.org,2002:seq")
_MAX_DEPTH = 64  # deeper than any config; stops alias loops (a: &a [*a])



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


def default_config_path() -> Path:
    """The repository's reference configuration, ``config/default.yaml``."""
    return Path(__file__).resolve().parents[2] / "config" / "default.yaml"


def display_path(path: Path | str) -> str:
    """``path`` relative to the working directory when it lies below it (shorter messages)."""
    p = Path(path)
    try:
        return str(p.resolve().relative_to(Path.cwd()))
    except (ValueError, OSError):
        return str(p)


def format_loc(loc: Loc) -> str:
    """``('steps', 3, 'hand')`` → ``steps[3].hand``; the empty path is ``(top level)``."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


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
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError([f"{source}: file not found"]) from None
    except IsADirectoryError:
        raise ConfigError([f"{source}: is a directory, expected a YAML file"]) from None
    except UnicodeDecodeError:
        raise ConfigError([f"{source}: not a UTF-8 text file"]) from None
    except OSError as exc:
        raise ConfigError([f"{source}: cannot read: {exc.strerror or exc}"]) from None

    yaml = YAML(typ="safe", pure=True)
    try:
        root = yaml.compose(text)
    except MarkedYAMLError as exc:
        raise ConfigError([_syntax_message(source, exc)]) from None
    except YAMLError as exc:
        raise ConfigError([f"{source}: YAML syntax error: {exc}"]) from None
    if root is None:
        raise ConfigError([f"{source}:1: the file is empty (expected a mapping)"])

    builder = _Builder(source, yaml)
    data = builder.build(root, (), 0)
    if builder.errors:
        raise ConfigError(builder.errors)
    return YamlDocument(source, data, builder.lines)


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

    def _error(self, node: Node, loc: Loc, message: str) -> None:
        self.errors.append(f"{self.source}:{node.start_mark.line + 1}: {format_loc(loc)}: {message}")

    def build(self, node: Node, loc: Loc, depth: int) -> Any:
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
            return self.constructor.construct_object(node, deep=True)
        except YAMLError:
            self._error(node, loc, f"unsupported YAML tag '{node.tag}'")
            return None


# --- pydantic errors → messages -------------------------------------------------------------


def validation_messages(
    exc: ValidationError,
    data: Any,
    origins: Origins,
    source: str,
    model: type[BaseModel] | None = None,
) -> list[str]:
    """One ``FILE:LINE: path: message`` string per pydantic error.

    Args:
        exc: the error raised by ``model_validate(data)``.
        data: the plain values that were validated (to tell YAML keys from union tags).
        origins: YAML path → (file, line), e.g. from :meth:`YamlDocument.origins`.
        source: the file named when a path has no known line.
        model: the validated model, to list the allowed keys next to an unknown one.

    Returns:
        The messages, ordered by file and line.
    """
    located = []
    seen_union_locs: set[Loc] = set()
    for err in exc.errors(include_url=False):
        pyd_loc = tuple(err["loc"])
        loc = _yaml_loc(pyd_loc, data)
        if len(loc) < len([p for p in pyd_loc if p != "[key]"]):
            # a union member's error: report one per YAML place, not one per member
            if loc in seen_union_locs:
                continue
            seen_union_locs.add(loc)
        where, line = _origin(loc, origins, source)
        message = _describe(err, loc)
        if err["type"] == "extra_forbidden" and model is not None:
            allowed = _allowed_keys(model, pyd_loc[:-1])
            if allowed:
                message += f" (expected one of: {', '.join(allowed)})"
        located.append((where, line, f"{where}:{line}: {format_loc(loc)}: {message}"))
    return [m for _, _, m in sorted(located, key=lambda x: (x[0], x[1]))]


def _allowed_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str]:
    """Field names of the model found at pydantic location ``loc`` below ``model``."""
    current: Any = model
    for part in loc:
        fields = getattr(current, "model_fields", None)
        if fields is None or part not in fields:
            continue  # a dict key or a union tag: stay on the same model
        current = _model_in(fields[part].annotation)
        if current is None:
            return []
    fields = getattr(current, "model_fields", None)
    return list(fields) if fields else []


def _model_in(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model inside ``annotation`` (itself, a dict's value type, or a union member)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def located_messages(items: list[tuple[Loc, str]], origins: Origins, source: str) -> list[str]:
    """Messages for checks done outside pydantic, given as (YAML path, message)."""
    out = []
    for loc, message in items:
        where, line = _origin(loc, origins, source)
        out.append(f"{where}:{line}: {format_loc(loc)}: {message}")
    return out


def _origin(loc: Loc, origins: Origins, source: str) -> tuple[str, int]:
    for n in range(len(loc), -1, -1):
        hit = origins.get(loc[:n])
        if hit is not None:
            return hit
    return source, 1


def _yaml_loc(loc: Loc, data: Any) -> Loc:
    """The YAML path of a pydantic location: drops union tags and ``[key]`` markers."""
    out: list[str | int] = []
    node = data
    for i, part in enumerate(loc):
        last = i == len(loc) - 1
        in_list = isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node)
        if in_list or (isinstance(node, dict) and part in node):
            out.append(part)
            node = node[part]
        elif part == "[key]":
            break
        elif last and isinstance(node, dict):
            out.append(part)  # a missing key: reported at its parent's line
        # otherwise a union tag pydantic put into the location: not in the YAML
    return tuple(out)


_QUOTED = re.compile(r"'([^']*)'")
_TYPE_WORDS = {
    "float": "a number",
    "int": "an integer",
    "bool": "true or false",
    "string": "a string",
    "dict": "a mapping",
    "model": "a mapping",
    "list": "a list",
    "tuple": "a list",
}
_BOUNDS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}


def _describe(err: Any, loc: Loc) -> str:
    kind: str = err["type"]
    ctx = err.get("ctx") or {}
    value = err.get("input")
    if kind == "extra_forbidden":
        return f"unknown key '{loc[-1] if loc else value}'"
    if kind in ("enum", "literal_error"):
        expected = ", ".join(_QUOTED.findall(str(ctx.get("expected", ""))))
        return f"unknown {_noun(tuple(err['loc']), loc)} {_show(value)} (expected one of: {expected})"
    if kind in _BOUNDS:
        bound = next(iter(ctx.values()), "?")
        return f"{_show(value)} is out of range (must be {_BOUNDS[kind]} {bound})"
    if kind == "missing":
        return "required key is missing"
    if kind == "value_error":
        return str(ctx.get("error", err["msg"]))
    if kind in {"union_tag_invalid", "union_tag_not_found"}:
        return f"unexpected value {_show(value)}"
    for word, wanted in _TYPE_WORDS.items():
        if kind.startswith(word + "_") or kind == f"{word}_type":
            return f"expected {wanted}, got {_show(value)}"
    return f"{err['msg']} (got {_show(value)})"


def _noun(pyd_loc: tuple[Any, ...], loc: Loc) -> str:
    """What the bad value names: the field (``action``), or for a bad mapping key its singular."""
    names = [p for p in loc if isinstance(p, str)]
    if pyd_loc and pyd_loc[-1] == "[key]":
        parent = names[-2] if len(names) >= 2 else "key"
        return parent[:-1] if parent.endswith("s") else parent
    return names[-1] if names else "value"


def _show(value: Any) -> str:
    if isinstance(value, str):
        return f"'{value}'"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if value is None:
        return "null"
    return repr(value)


# --- the configuration ----------------------------------------------------------------------


def deep_merge(base: Any, overrides: Mapping[Any, Any]) -> Any:
    """``overrides`` merged onto ``base`` key by key (mappings merge, anything else replaces)."""
    if not isinstance(base, dict):
        return dict(overrides)
    merged = dict(base)
    for key, value in overrides.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), dict):
            merged[key] = deep_merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def _override_paths(overrides: Mapping[Any, Any], prefix: Loc = ()) -> Origins:
    """Every path of an override without a file: errors there say ``<overrides>``, not a line."""
    out: Origins = {}
    for key, value in overrides.items():
        path = (*prefix, key)
        out[path] = ("<overrides>", 0)
        if isinstance(value, Mapping):
            out.update(_override_paths(value, path))
    return out


def validate_model(model: type[BaseModel], data: Any, origins: Origins, source: str) -> Any:
    """``model.model_validate(data)``, with errors turned into located messages.

    Raises:
        ConfigError: one message per validation error.
    """
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(validation_messages(exc, data, origins, source, model)) from None


def load_config(
    path: Path | str | None = None,
    overrides: Mapping[str, Any] | None = None,
    *,
    overrides_origins: Origins | None = None,
) -> SupervisorConfig:
    """Load and validate a configuration file.

    Args:
        path: the YAML file; None means :func:`default_config_path`.
        overrides: values deep-merged onto the file before validation (a scenario's ``config:``).
        overrides_origins: where the override keys came from, so errors in them name that file.

    Returns:
        The validated, frozen configuration.

    Raises:
        ConfigError: any problem with the file or the values, every one listed.
    """
    doc = load_yaml_with_lines(default_config_path() if path is None else path)
    data = doc.data
    origins = doc.origins()
    if overrides:
        data = deep_merge(data, overrides)
        origins.update(_override_paths(overrides) if overrides_origins is None else overrides_origins)
    cfg: SupervisorConfig = validate_model(SupervisorConfig, data, origins, doc.source)
    directions = {
        d.value: (b.linear, b.angular) if isinstance(b, Twist) else None
        for d, b in cfg.gestures.pointing.directions.items()
    }
    cross = [
        (("gestures", "pointing", "directions", *loc), msg)
        for loc, msg in twist_limit_errors(directions, cfg.control)
    ]
    cross += cross_section_errors(cfg)
    if cross:
        raise ConfigError(located_messages(cross, origins, doc.source))
    return cfg
