"""``config/default.yaml`` is the complete, valid reference of the configuration schema."""

from __future__ import annotations

import types
import typing
from collections.abc import Iterator
from typing import Any

from pydantic import BaseModel

from supervisor.config.schema import SupervisorConfig
from supervisor.files.config_file import default_config_path, load_config
from supervisor.files.yaml_reader import load_yaml_with_lines


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return [m for arg in typing.get_args(annotation) for m in _models_in(arg)]
    return []


def schema_paths(model: type[BaseModel], prefix: tuple[str, ...] = ()) -> Iterator[tuple[str, ...]]:
    """Every field path of the model tree (nested models are walked, dict values are not)."""
    for name, info in model.model_fields.items():
        path = (*prefix, name)
        yield path
        for sub in _models_in(info.annotation):
            yield from schema_paths(sub, path)


def _present(data: Any, path: tuple[str, ...]) -> bool:
    for part in path:
        if not isinstance(data, dict) or part not in data:
            return False
        data = data[part]
    return True


def test_default_yaml_validates() -> None:
    assert isinstance(load_config(default_config_path()), SupervisorConfig)


def test_every_schema_field_appears_in_default_yaml() -> None:
    data = load_yaml_with_lines(default_config_path()).data
    missing = [".".join(p) for p in schema_paths(SupervisorConfig) if not _present(data, p)]
    assert missing == [], f"document these keys in config/default.yaml: {', '.join(missing)}"


def _differences(a: Any, b: Any, path: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b), key=str)
                for d in _differences(a.get(k), b.get(k), f"{path}.{k}" if path else str(k))]
    return [] if a == b else [f"{path}: yaml {a!r} != default {b!r}"]


def test_default_yaml_values_are_the_schema_defaults() -> None:
    # the reference documents the defaults: loading it or using no file must be the same config
    differ = _differences(load_config(default_config_path()).model_dump(), SupervisorConfig().model_dump())
    assert differ == [], "config/default.yaml and the schema defaults disagree: " + "; ".join(differ)


def test_every_value_field_is_described() -> None:
    # sections and sub-sections are documented by their class docstring; values by description=
    undocumented = []
    for path in schema_paths(SupervisorConfig):
        model: type[BaseModel] = SupervisorConfig
        for part in path[:-1]:
            model = _models_in(model.model_fields[part].annotation)[0]
        info = model.model_fields[path[-1]]
        if not _models_in(info.annotation) and not info.description:
            undocumented.append(".".join(path))
    assert undocumented == [], f"give these fields a description=: {', '.join(undocumented)}"


def test_each_section_has_its_pointer_comment() -> None:
    text = default_config_path().read_text(encoding="utf-8")
    missing = [
        name for name in SupervisorConfig.model_fields
        if f"# --- {name} section: see supervisor/config/{name}.py ---" not in text
    ]
    assert missing == []
