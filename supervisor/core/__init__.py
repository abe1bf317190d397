"""The pure decision core: failsafe rules, state machine, homing, and the scenario engine.

``from supervisor.core import SupervisorCore`` works; it is imported lazily so that
``supervisor.core.types`` (used by the config models) does not pull in the whole core.
"""

from __future__ import annotations

from typing import Any

__all__ = ["SupervisorCore"]


def __getattr__(name: str) -> Any:
    if name == "SupervisorCore":
        from supervisor.core.engine import SupervisorCore  # noqa: PLC0415 (lazy on purpose)

        return SupervisorCore
    raise AttributeError(f"module 'supervisor.core' has no attribute {name!r}")
