"""``daemon:`` section of the configuration (placeholder: its owner fills it in)."""

from __future__ import annotations

from supervisor.config.base import StrictModel


class DaemonConfig(StrictModel):
    """``daemon:`` section."""
