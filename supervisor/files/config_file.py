"""Configuration files: read one (bounded, with the line of every key), hand it to the config layer.

The config layer (:mod:`supervisor.config.validation`) validates the document; this module is the
only place a configuration file is opened. Setup-path only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from supervisor.config.daemon import DaemonConfig
from supervisor.config.document import Origins
from supervisor.config.schema import SupervisorConfig
from supervisor.config.validation import ConfigCheck, validate_config, validate_daemon_section
from supervisor.files.yaml_reader import load_yaml_with_lines


def default_config_path() -> Path:
    """The repository's reference configuration, ``config/default.yaml``."""
    return Path(__file__).resolve().parents[2] / "config" / "default.yaml"


def load_config(
    path: Path | str | None = None,
    overrides: Mapping[str, Any] | None = None,
    *,
    overrides_origins: Origins | None = None,
    checks: Sequence[ConfigCheck] = (),
) -> SupervisorConfig:
    """Read and validate a configuration file (see :func:`~supervisor.config.validation.validate_config`).

    Args:
        path: the YAML file; None means :func:`default_config_path`.
        overrides, overrides_origins, checks: as :func:`~supervisor.config.validation.validate_config`.

    Raises:
        ConfigError: any problem with the file or the values, every one listed.
    """
    doc = load_yaml_with_lines(default_config_path() if path is None else path)
    return validate_config(doc, overrides, overrides_origins=overrides_origins, checks=checks)


def load_daemon_section(path: Path | str | None = None) -> DaemonConfig:
    """Only the ``daemon:`` section of a config file, validated alone (what a daemon client needs).

    Raises:
        ConfigError: the file cannot be read as YAML, or its ``daemon:`` section is invalid.
    """
    return validate_daemon_section(load_yaml_with_lines(default_config_path() if path is None else path))
