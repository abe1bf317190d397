"""systemd ``sd_notify`` from the control loop: READY=1, WATCHDOG=1, STATUS=, STOPPING=1.

The watchdog ping is sent from the control tick itself (:meth:`SystemdNotifier.tick`), never
from a side thread: if the loop hangs, the pings stop, systemd kills the process after
``WatchdogSec`` and the drives stop by themselves when our frames stop. Without systemd
(``NOTIFY_SOCKET`` unset) every call is a cheap no-op, so the daemon runs the same by hand.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping

import sdnotify

from supervisor.config.daemon import WatchdogConfig

log = logging.getLogger(__name__)


def watchdog_interval_s(environ: Mapping[str, str], pid: int) -> float | None:
    """The watchdog interval systemd asks for, or ``None`` when it asks for none.

    Args:
        environ: the process environment (``WATCHDOG_USEC``, ``WATCHDOG_PID``).
        pid: this process's id; a ``WATCHDOG_PID`` naming another process means "not us".

    Returns:
        Seconds between deadline misses (systemd's ``WatchdogSec``), or ``None``.
    """
    usec = environ.get("WATCHDOG_USEC", "")
    target = environ.get("WATCHDOG_PID", "")
    if not usec.isdigit() or int(usec) == 0:
        return None
    if target and (not target.isdigit() or int(target) != pid):
        return None
    return int(usec) / 1_000_000


class SystemdNotifier:
    """Sends sd_notify messages when running under systemd; a no-op otherwise.

    Tick-path methods (:meth:`tick`) never block: the datagram socket is non-blocking and a full
    queue on systemd's side drops the message (the next tick tries again).
    """

    def __init__(self, cfg: WatchdogConfig, environ: Mapping[str, str] | None = None) -> None:
        env = os.environ if environ is None else environ
        self._notifier: sdnotify.SystemdNotifier | None = None
        if env.get("NOTIFY_SOCKET"):
            notifier = sdnotify.SystemdNotifier()
            if notifier.socket is not None:
                notifier.socket.setblocking(False)
                self._notifier = notifier
            else:
                log.warning("NOTIFY_SOCKET is set but cannot be connected; no systemd notifications")
        interval = watchdog_interval_s(env, os.getpid()) if cfg.enabled else None
        self.ping_period_s: float | None = interval * cfg.ping_fraction if interval else None
        self._last_ping: float | None = None
        self._last_status: str | None = None
        self.is_ready = False

    @property
    def active(self) -> bool:
        """True when a systemd notification socket is connected."""
        return self._notifier is not None

    def _send(self, message: str) -> None:
        if self._notifier is not None:
            self._notifier.notify(message)

    def ready(self, status: str) -> None:
        """Tell systemd that start-up finished (bus, drives, models and source are up)."""
        self.is_ready = True
        self._last_status = status
        self._send(f"READY=1\nSTATUS={status}")
        log.info("ready: %s", status)

    def tick(self, now: float, status: str) -> None:
        """Called once per control tick: ping the watchdog when due; send STATUS when it changed.

        Tick-path (must not block).

        Args:
            now: loop time (monotonic seconds).
            status: one-line state and cause, e.g. ``estop (startup)``.
        """
        parts: list[str] = []
        if self.ping_period_s is not None and (
            self._last_ping is None or now - self._last_ping >= self.ping_period_s
        ):
            self._last_ping = now
            parts.append("WATCHDOG=1")
        if status != self._last_status:
            self._last_status = status
            parts.append(f"STATUS={status}")
        if parts:
            self._send("\n".join(parts))

    def status(self, status: str) -> None:
        """Send a STATUS= line now (setup-path; e.g. while starting or after a refused reload)."""
        self._last_status = status
        self._send(f"STATUS={status}")

    def stopping(self, status: str) -> None:
        """Tell systemd the daemon is shutting down."""
        self._send(f"STOPPING=1\nSTATUS={status}")
