"""The whole configuration: one section model per module (owner module named in each)."""

from __future__ import annotations

from pydantic import Field

from supervisor.config.base import StrictModel
from supervisor.config.can import CanConfig
from supervisor.config.control import ControlConfig
from supervisor.config.daemon import DaemonConfig
from supervisor.config.gestures import GesturesConfig
from supervisor.config.perception import PerceptionConfig
from supervisor.config.proximity import ProximityConfig


class SupervisorConfig(StrictModel):
    """Root of ``config/default.yaml``."""

    gestures: GesturesConfig = Field(default_factory=GesturesConfig)
    control: ControlConfig = Field(default_factory=ControlConfig)
    proximity: ProximityConfig = Field(default_factory=ProximityConfig)
    perception: PerceptionConfig = Field(default_factory=PerceptionConfig)
    can: CanConfig = Field(default_factory=CanConfig)
    daemon: DaemonConfig = Field(default_factory=DaemonConfig)
