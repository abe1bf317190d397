"""``daemon:`` section: how ``gesture-supervisor run`` behaves as a long-running service.

Control socket, Prometheus metrics, the event journal, the systemd watchdog and logging. None of
these settings changes what the robot does; they change how it is operated and observed. The
only exception is ``journal.stop_on_journal_failure``, which makes an unwritable journal a stop.

Null paths are resolved against the environment by :mod:`supervisor.daemon.paths`, not here:
these models only describe (the core imports the config, and must not read the environment).
"""

from __future__ import annotations

import ipaddress
import re
from enum import StrEnum

from pydantic import Field, field_validator, model_validator

from supervisor.config.base import StrictModel, checked_ip_address


class SocketConfig(StrictModel):
    """``daemon.socket``: the local control socket used by ``status``, ``reset`` and ``reload``."""

    path: str | None = Field(
        default=None,
        description="Unix socket path; null: $RUNTIME_DIRECTORY/control.sock under systemd, "
        "/run/gesture-supervisor/control.sock as root, else in $XDG_RUNTIME_DIR/gesture-supervisor.",
    )
    mode: int = Field(
        default=0o660, ge=0o600, le=0o770,
        description="Permission bits of the socket file (owner and group only; others never).",
    )
    group: str | None = Field(
        default=None, min_length=1, max_length=64,
        description="Group whose members may use the socket; null: only the daemon's user and root.",
    )

    @field_validator("mode", mode="before")
    @classmethod
    def _octal_string(cls, value: object) -> object:
        # YAML 1.2 reads 0660 as decimal; accept the octal spelling as a string ("0660")
        if isinstance(value, str) and re.fullmatch(r"0?o?[0-7]{3,4}", value):
            return int(value.lstrip("0o") or "0", 8)
        if isinstance(value, int) and 600 <= value <= 777 and set(str(value)) <= set("01234567"):
            raise ValueError(f'mode {value} reads as decimal in YAML; write "0{value}" or 0o{value}')
        return value

    @field_validator("mode")
    @classmethod
    def _no_access_for_others(cls, value: int) -> int:
        if value & 0o007:
            raise ValueError(f"mode {value:#o} gives access to other users; use at most 0o770")
        if value & 0o600 != 0o600:
            raise ValueError(f"mode {value:#o} must give the owner read and write (0o600)")
        return value


class MetricsConfig(StrictModel):
    """``daemon.metrics``: the Prometheus endpoint (read-only; it offers no control)."""

    enabled: bool = Field(default=True, description="Serve /metrics over HTTP.")
    address: str = Field(
        default="127.0.0.1", min_length=1, max_length=64,
        description="IP address to bind; loopback unless allow_non_loopback is true.",
    )
    port: int = Field(default=9109, ge=0, le=65535, description="TCP port; 0 picks a free one.")
    allow_non_loopback: bool = Field(
        default=False, description="Permit binding metrics to a non-loopback address."
    )

    @field_validator("address")
    @classmethod
    def _is_ip(cls, value: str) -> str:
        return checked_ip_address(value)

    @model_validator(mode="after")
    def _loopback_unless_allowed(self) -> MetricsConfig:
        if not self.allow_non_loopback and not ipaddress.ip_address(self.address).is_loopback:
            raise ValueError(
                f"address {self.address} is not loopback; set allow_non_loopback: true to expose "
                "metrics on the network"
            )
        return self


class JournalConfig(StrictModel):
    """``daemon.journal``: the append-only event journal on disk (JSON lines)."""

    enabled: bool = Field(default=True, description="Write the event journal.")
    dir: str | None = Field(
        default=None,
        description="Journal directory; null: $STATE_DIRECTORY/journal under systemd, "
        "/var/lib/gesture-supervisor/journal as root, else ~/.local/state/gesture-supervisor/journal.",
    )
    max_bytes: int = Field(
        default=8 * 1024 * 1024, ge=4096, le=1024**3,
        description="Rotate the current file when it grows beyond this size.",
    )
    rotate_count: int = Field(
        default=5, ge=1, le=100, description="Rotated files kept (journal.jsonl.1 … .N)."
    )
    flush_interval_s: float = Field(
        default=1.0, ge=0.0, le=60.0,
        description="fsync at most this often; a power cut loses at most this last interval.",
    )
    queue_size: int = Field(
        default=10000, ge=100, le=1_000_000,
        description="Records buffered between the control loop and the writer; overflow is counted.",
    )
    stop_on_journal_failure: bool = Field(
        default=False,
        description="An unwritable journal stops the daemon (quick stop, EStop frames, exit 1) "
        "instead of only being reported.",
    )


class WatchdogConfig(StrictModel):
    """``daemon.watchdog``: systemd notifications (READY, WATCHDOG, STATUS)."""

    enabled: bool = Field(
        default=True,
        description="Send WATCHDOG=1 from the control tick when systemd asks for it (WatchdogSec).",
    )
    ping_fraction: float = Field(
        default=0.5, ge=0.1, le=0.9,
        description="Ping every this fraction of systemd's watchdog interval.",
    )


class LogLevel(StrEnum):
    """Python logging levels accepted in the config."""

    DEBUG = "debug"
    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


class LogFormat(StrEnum):
    """How log lines look: ``text`` for people, ``json`` for log shippers."""

    TEXT = "text"
    JSON = "json"


class LogConfig(StrictModel):
    """``daemon.log``: process logging (stderr; journald picks it up under systemd)."""

    level: LogLevel = Field(default=LogLevel.INFO, description="Minimum level logged.")
    format: LogFormat = Field(default=LogFormat.TEXT, description="text or json (one line per event).")


class DaemonConfig(StrictModel):
    """``daemon:`` section."""

    socket: SocketConfig = Field(default_factory=SocketConfig)
    metrics: MetricsConfig = Field(default_factory=MetricsConfig)
    journal: JournalConfig = Field(default_factory=JournalConfig)
    watchdog: WatchdogConfig = Field(default_factory=WatchdogConfig)
    log: LogConfig = Field(default_factory=LogConfig)
    status_interval_s: float = Field(
        default=0.2, ge=0.02, le=10.0,
        description="How often the loop refreshes the status snapshot served on the socket.",
    )
