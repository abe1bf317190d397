"""pydantic validation errors → one ``FILE:LINE: yaml.path: message`` per problem.

The lines come from :class:`~supervisor.config.document.YamlDocument`; a message names the YAML
path as the user wrote it (union tags and pydantic's ``[key]`` markers dropped) and, for an
unknown key, the keys that are allowed there. Setup-path only.
"""

from __future__ import annotations

import re
from typing import Any

from pydantic import BaseModel, ValidationError

from supervisor.config.document import Loc, Origins, format_loc
from supervisor.errors import ConfigError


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
        if err["type"] == "value_error" and loc and loc not in origins:
            # a check across fields failed on a block the file leaves to its defaults
            message += f" ({format_loc(loc)} is the default: not set in {where})"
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


def conflict_messages(
    items: list[tuple[Loc, str, tuple[Loc, ...]]], origins: Origins, source: str
) -> list[str]:
    """Messages for problems between settings, given as (YAML path, message, the other paths).

    A conflict is reported where the file says something: at its own path when the file sets
    it, else at the first other path the file sets, saying which default it conflicts with (a
    file with only ``control: {rate_hz: 20}`` is told about ``control.rate_hz``, not pointed at
    a line that does not hold the default). The remaining paths are named given or default.
    """
    out = []
    for loc, message, others in items:
        given = [path for path in (loc, *others) if path in origins]
        at = loc if loc in given or not given else given[0]
        where, line = _origin(at, origins, source)
        rest = [path for path in others if path not in (at, loc)]
        notes = [f"{format_loc(p)} from {origins[p][0]}:{origins[p][1]}" for p in rest if p in origins]
        defaults = [format_loc(p) for p in rest if p not in origins]
        if defaults:
            notes.append(f"default {', '.join(defaults)}")
        head = "" if at == loc else f"conflicts with the default {format_loc(loc)}: "
        tail = f" ({'; '.join(notes)})" if notes else ""
        out.append(f"{where}:{line}: {format_loc(at)}: {head}{message}{tail}")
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


_LENGTHS = frozenset({"string_too_short", "string_too_long", "too_short", "too_long"})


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
    if kind in _LENGTHS:  # before the type words: "string_too_short" is no wrong type
        short = "short" in kind
        limit = ctx.get("min_length" if short else "max_length", "?")
        unit = "characters" if kind.startswith("string") else "items"
        return (f"{_show(value)} is too {'short' if short else 'long'} "
                f"(at {'least' if short else 'most'} {limit} {unit})")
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
        return f"'{value}'" if len(value) <= 60 else f"'{value[:40]}...' ({len(value)} characters)"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if value is None:
        return "null"
    if isinstance(value, int) and value.bit_length() > 64:  # repr() refuses > 4300 digits
        return f"an integer of {value.bit_length()} bits"
    return repr(value)


def validate_model(model: type[BaseModel], data: Any, origins: Origins, source: str) -> Any:
    """``model.model_validate(data)``, with errors turned into located messages.

    Raises:
        ConfigError: one message per validation error.
    """
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(validation_messages(exc, data, origins, source, model)) from None
