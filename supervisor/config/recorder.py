"""``recorder:`` section: the incident recorder (what the robot saw, kept on disk).

It keeps the last seconds of everything the loop saw and decided in memory and writes them, with
the seconds after, to one MCAP file whenever the robot e-stops, a fault appears or an operator
resets (``supervisor.recording``). It does not change what the robot does.

A null ``dir`` is resolved against the environment by :mod:`supervisor.daemon.paths`.
"""

from __future__ import annotations

from pydantic import Field

from supervisor.config.base import StrictModel


class RecorderConfig(StrictModel):
    """``recorder``: the incident recorder (ring buffer in memory, MCAP files on disk)."""

    enabled: bool = Field(
        default=True, description="Keep the last seconds in memory and write an MCAP file per incident."
    )
    dir: str | None = Field(
        default=None,
        description="Where the recordings go; null: $STATE_DIRECTORY/incidents under systemd, "
        "/var/lib/gesture-supervisor/incidents as root, else ~/.local/state/gesture-supervisor/incidents.",
    )
    buffer_s: float = Field(
        default=10.0, ge=1.0, le=120.0, description="Seconds before the incident kept in memory."
    )
    after_s: float = Field(
        default=2.0, ge=0.0, le=30.0, description="Seconds after the incident added to its recording."
    )
    frame_rate_hz: float = Field(
        default=5.0, ge=0.0, le=30.0,
        description="Camera frames kept per second (JPEG); 0: no frames, only landmarks and the rest.",
    )
    frame_width_px: int = Field(
        default=320, ge=64, le=1920, description="Frames are shrunk to this width (aspect kept)."
    )
    jpeg_quality: int = Field(default=70, ge=10, le=95, description="JPEG quality of the kept frames.")
    max_buffer_mb: float = Field(
        default=64.0, ge=1.0, le=2048.0,
        description="Memory the ring buffer may hold; the oldest messages go first beyond it.",
    )
    max_recordings: int = Field(
        default=50, ge=1, le=100_000, description="Recordings kept on disk; the oldest are removed."
    )
    max_age_days: float = Field(
        default=30.0, ge=0.01, le=3650.0, description="Recordings older than this are removed."
    )
    max_total_mb: float = Field(
        default=500.0, ge=1.0, le=1_000_000.0,
        description="Disk all recordings may take together; the oldest are removed beyond it.",
    )
