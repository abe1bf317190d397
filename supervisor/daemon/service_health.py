"""What a failing daemon service does: the observer failure policy, in one place.

The daemon's services run in the control loop's thread after every tick (one loop observer,
:class:`~supervisor.daemon.services.DaemonServices`). They used to share one fate: any
exception removed the whole observer, so a metrics bug also froze ``status``, silenced the
journal, lost a reset's verdict and stopped the watchdog pings. Now each service's share of the
tick runs as its own *duty*; a failing duty is counted, logged (with its traceback once per
episode), and named in ``status`` and ``STATUS=``; the other duties go on. What each failure
means for the robot:

========================  ===================================================  ==================
failure                   what the daemon does                                 robot / watchdog
========================  ===================================================  ==================
metrics (update, HTTP)    counted, logged, ``; metrics failing``                runs on / pings
journal (disk, code)      counted, logged, ``; journal failing``; records       runs on, or stops
                          counted as lost                                       with
                                                                                ``stop_on_journal_
                                                                                failure`` / pings
status snapshot           ``status`` answers ``ok: false`` ("status             runs on / pings
                          unavailable") rather than a stale state
reset verdict             the operator is answered before the verdict is        unchanged / pings
                          counted and journaled; a reset whose verdict cannot
                          be read answers "verdict unknown: check status"
reload                    a validation thread that cannot start, or no          old config stays /
                          verdict within 4 s: refused, the next one runs;       pings
                          any other error: counted, logged
control socket thread     ``; control socket down`` in ``STATUS=`` and the      runs on (the CAN
dies                      log, journaled; the CAN reset panel still works       reset panel still
                                                                                works) / pings
the observer itself       (a bug outside these duties) the loop logs the        quick stop, EStop
raises                    traceback and stops: exit 1, systemd restarts it      frames, exit 1;
                          latched                                               restart latched
========================  ===================================================  ==================

The watchdog ping (``WATCHDOG=1``) is the last duty of every tick and does not depend on the
others: it says the control loop runs, which stays true while a service fails. It stops only
when the loop stops (a stuck tick, or the stop above).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import ParamSpec

log = logging.getLogger(__name__)

P = ParamSpec("P")
_RELOG_INTERVAL_S = 60.0  # a failing duty logs its traceback once, then a line at most this often


class ServiceHealth:
    """Runs the daemon's per-tick duties so that one failing duty cannot take the others along."""

    def __init__(self, on_change: Callable[[], None] = lambda: None) -> None:
        """
        Args:
            on_change: called when a service starts or stops failing (to refresh ``STATUS=``).
        """
        self._on_change = on_change
        self.failing: dict[str, str] = {}  # service -> its last error
        self.failures: dict[str, int] = {}  # service -> failed duties since start
        self._last_log: dict[str, float] = {}

    def run(self, service: str, duty: Callable[P, None], *args: P.args, **kwargs: P.kwargs) -> bool:
        """Run one duty of ``service``; False (and the failure recorded) when it raised."""
        try:
            duty(*args, **kwargs)
        except Exception as exc:  # the policy: contain it, count it, say it
            self.fail(service, f"{type(exc).__name__}: {exc}", traceback=True)
            return False
        self.recover(service)
        return True

    def fail(self, service: str, error: str, *, traceback: bool = False) -> None:
        """Record a failure of ``service`` found some other way (e.g. a thread that died)."""
        self.failures[service] = self.failures.get(service, 0) + 1
        first = service not in self.failing
        self.failing[service] = error
        now = time.monotonic()
        if first or now - self._last_log.get(service, -_RELOG_INTERVAL_S) >= _RELOG_INTERVAL_S:
            self._last_log[service] = now
            if first and traceback:
                log.exception("daemon service %s failed: %s (the other services go on)", service, error)
            else:
                log.error("daemon service %s failing: %s (%d failures)", service, error,
                          self.failures[service])  # fmt: skip
        if first:
            self._on_change()

    def recover(self, service: str) -> None:
        if self.failing.pop(service, None) is not None:
            log.warning("daemon service %s works again", service)
            self._on_change()

    def status_suffix(self) -> str:
        """``; metrics failing; control socket down`` (empty when all is well)."""
        return "".join(f"; {_PHRASES.get(s, f'{s} failing')}" for s in sorted(self.failing))

    def as_dict(self) -> dict[str, object]:
        return {"failing": dict(self.failing), "failures": dict(self.failures)}


_PHRASES = {"control_socket": "control socket down", "metrics_endpoint": "metrics endpoint down"}
