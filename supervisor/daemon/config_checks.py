"""The one validation path of ``check-config``, ``run`` and a reload: what they all refuse.

:func:`load_checked_config` is :func:`~supervisor.files.config_file.load_config` with every check
that needs more than the file: what this machine cannot honour (:mod:`.host_checks`) and the
safety envelope, computed with what each drive will really do (its EDS,
:mod:`supervisor.actuation.drive_capabilities`). A config one of them refuses is refused by all
three, each problem as ``FILE:LINE: path: message`` (``run`` exits 2, a reload keeps the running
config). Set-up path only.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from supervisor.actuation.drive_capabilities import drive_models
from supervisor.config.document import Origins
from supervisor.config.schema import SupervisorConfig
from supervisor.daemon.host_checks import host_problems
from supervisor.files.config_file import load_config

if TYPE_CHECKING:
    from supervisor.safety.envelope import Envelope, Problem


def envelope_of(cfg: SupervisorConfig, measured_latency_s: float | None = None) -> Envelope:
    """The safety envelope of ``cfg`` with its drives as their EDS files describe them."""
    # imported when a config has got this far: the envelope runs the evidence filter (filterpy,
    # scipy: ~1 s of imports under load), which a file refused while it is read never needs
    from supervisor.safety.envelope import compute_envelope  # noqa: PLC0415

    return compute_envelope(cfg, drive_models(cfg), measured_latency_s)


def envelope_problems(cfg: SupervisorConfig) -> list[Problem]:
    """Every bound of the safety envelope that ``cfg`` breaks."""
    return envelope_of(cfg).problems()


CHECKS = (host_problems, envelope_problems)


def load_checked_config(
    path: Path | str | None,
    overrides: Mapping[str, Any] | None = None,
    *,
    overrides_origins: Origins | None = None,
) -> SupervisorConfig:
    """Load, validate and check a config as ``check-config``, ``run`` and a reload all do.

    Raises:
        ConfigError: every problem, each naming file, line and key.
    """
    return load_config(path, overrides, overrides_origins=overrides_origins, checks=CHECKS)
