"""A read YAML document → validated :class:`SupervisorConfig`, every error naming file, line, path.

A pydantic error at ``('gestures', 'fist', 'action')`` becomes::

    config/default.yaml:42: gestures.fist.action: unknown action 'hom' (expected one of: estop, ...)

The document comes from the edge that reads files (:mod:`supervisor.files.config_file`:
``load_config(path)``); the messages are :mod:`supervisor.config.messages`. Nothing here opens
a file or runs in the control tick.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from pydantic import Field

from supervisor.config.base import StrictModel
from supervisor.config.control import twist_limit_errors
from supervisor.config.daemon import DaemonConfig
from supervisor.config.document import Loc, Origins, YamlDocument
from supervisor.config.gestures import Twist
from supervisor.config.messages import conflict_messages, validate_model
from supervisor.config.safety_design import safety_design_problems
from supervisor.config.schema import SupervisorConfig, cross_section_errors
from supervisor.errors import ConfigError

ConfigCheck = Callable[[SupervisorConfig], list[tuple[Loc, str]]]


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


def validate_config(
    doc: YamlDocument,
    overrides: Mapping[str, Any] | None = None,
    *,
    overrides_origins: Origins | None = None,
    checks: Sequence[ConfigCheck] = (),
) -> SupervisorConfig:
    """Validate a configuration document (as read by :mod:`supervisor.files.config_file`).

    Args:
        doc: the file's values and the line of every key.
        overrides: values deep-merged onto the file before validation (a scenario's ``config:``).
        overrides_origins: where the override keys came from, so errors in them name that file.
        checks: more checks of the validated config, each giving (YAML path, message) per
            problem; ``check-config`` and ``run`` pass what only the machine can tell
            (:mod:`supervisor.daemon.host_checks`), so both accept the same files.

    Returns:
        The validated, frozen configuration.

    Raises:
        ConfigError: any problem with the values, every one listed.
    """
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
        (("gestures", "pointing", "directions", *loc), msg, others)
        for loc, msg, others in twist_limit_errors(directions, cfg.control)
    ]
    cross += cross_section_errors(cfg)
    # safety design and host checks name one setting each: no other paths to report
    cross += [(loc, msg, ()) for loc, msg in safety_design_problems(cfg)]
    for check in checks:
        cross += [(loc, msg, ()) for loc, msg in check(cfg)]
    if cross:
        raise ConfigError(conflict_messages(cross, origins, doc.source))
    return cfg


class _DaemonSection(StrictModel):
    daemon: DaemonConfig = Field(default_factory=DaemonConfig)


def validate_daemon_section(doc: YamlDocument) -> DaemonConfig:
    """Only the ``daemon:`` section of a config document, validated alone.

    What a client of the daemon needs (socket and journal paths): a mistake elsewhere in the
    file is the daemon's to judge (``reload`` refuses it and journals why), not the client's.

    Raises:
        ConfigError: its ``daemon:`` section is invalid.
    """
    section = doc.data.get("daemon") if isinstance(doc.data, dict) else None
    data = {} if section is None else {"daemon": section}
    validated: _DaemonSection = validate_model(_DaemonSection, data, doc.origins(), doc.source)
    return validated.daemon
