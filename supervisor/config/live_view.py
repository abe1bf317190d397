"""``live_view:`` section: the recorder's channels live over the Foxglove WebSocket protocol.

Off by default, loopback by default; any other address needs a token (the view shows the camera).
It does not change what the robot does.
"""

from __future__ import annotations

import ipaddress

from pydantic import Field, field_validator, model_validator

from supervisor.config.base import StrictModel, checked_ip_address


class LiveViewConfig(StrictModel):
    """``live_view``: the recorder's channels live over the Foxglove WebSocket protocol."""

    enabled: bool = Field(default=False, description="Serve the live view (Foxglove: open ws://address:port).")
    address: str = Field(
        default="127.0.0.1", min_length=1, max_length=64,
        description="IP address to bind; a non-loopback address needs a token.",
    )
    port: int = Field(default=8765, ge=0, le=65535, description="TCP port; 0 picks a free one.")
    token: str | None = Field(
        default=None, min_length=16, max_length=256,
        description="Secret a client must send (ws://host:port/?token=...); required off loopback.",
    )
    frame_rate_hz: float = Field(
        default=10.0, ge=0.0, le=30.0, description="Camera frames sent per second (JPEG); 0: none."
    )

    @field_validator("address")
    @classmethod
    def _is_ip(cls, value: str) -> str:
        return checked_ip_address(value)

    @model_validator(mode="after")
    def _token_off_loopback(self) -> LiveViewConfig:
        # the live view shows the camera: nobody on the network watches without the secret
        if self.token is None and not ipaddress.ip_address(self.address).is_loopback:
            raise ValueError(
                f"address {self.address} is not loopback; set a token (16+ characters) that clients "
                "must send to watch the camera from the network"
            )
        return self
