"""Base class of every configuration model: unknown keys are errors (Frigate, Klipper)."""

from __future__ import annotations

import ipaddress

from pydantic import BaseModel, ConfigDict


class StrictModel(BaseModel):
    """A frozen pydantic model that forbids unknown keys."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


def checked_ip_address(value: str) -> str:
    """``value`` if it is an IP address (a field validator's body: the bind address of a server).

    Raises:
        ValueError: not an IP address (a host name is refused: binding must not depend on DNS).
    """
    try:
        ipaddress.ip_address(value)
    except ValueError:
        raise ValueError(f"'{value}' is not an IP address (e.g. 127.0.0.1 or ::1)") from None
    return value
