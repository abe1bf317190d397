"""An operator's ``reset`` over the control socket: asked in the socket thread, answered by the tick.

The socket thread posts one ticket and asks the loop for one tick of ``reset_requested``
(:meth:`~supervisor.runtime.control_loop.ControlLoop.request_reset`); the first tick that carried
it reads the core's verdict (its ``reset`` event) into the ticket and wakes the socket thread.
The core applies its usual conditions: a reset never restarts motion.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from supervisor.daemon.control_socket import PeerCredentials
from supervisor.daemon.metrics import DaemonMetrics
from supervisor.vocabulary import State

if TYPE_CHECKING:
    from supervisor.runtime.control_loop import ControlLoop, TickRecord

log = logging.getLogger("supervisor.daemon.services")  # one logger for the daemon services

_RESET_REPLY_TIMEOUT_S = 2.0


@dataclass(slots=True)
class _ResetTicket:
    peer: PeerCredentials
    before: State | None = None
    reply: dict[str, object] | None = None
    done: threading.Event = field(default_factory=threading.Event)


class SocketResets:
    """At most one reset request in flight; its verdict goes to the metrics and the journal."""

    def __init__(self, metrics: DaemonMetrics, record: Callable[..., None]) -> None:
        """
        Args:
            metrics: counts each verdict (``resets{source="socket"}``).
            record: journals it, called as ``record(kind, t, **fields)``.
        """
        self._metrics = metrics
        self._record = record
        self._lock = threading.Lock()
        self._pending: _ResetTicket | None = None

    def request(self, peer: PeerCredentials, loop: ControlLoop | None) -> dict[str, object]:
        """Ask the loop for a reset and wait for the core's verdict (socket thread)."""
        if loop is None or loop.stopping:
            return {"ok": False, "error": "the control loop is not running"}
        ticket = _ResetTicket(peer)
        with self._lock:
            if self._pending is not None:
                return {"ok": False, "error": "another reset request is being processed"}
            self._pending = ticket
        loop.request_reset()
        if not ticket.done.wait(_RESET_REPLY_TIMEOUT_S):
            with self._lock:
                if self._pending is ticket:
                    self._pending = None
            return {"ok": False, "error": "the control loop did not take the reset (is it running?)"}
        return ticket.reply or {"ok": False, "error": "no verdict"}

    def finish(self, record: TickRecord, before: State) -> None:
        """Answer the pending request from the tick that carried it (tick-path).

        Args:
            record: the finished tick.
            before: the state before this tick.
        """
        ticket = self._pending
        # the first tick that carried reset_requested after the operator asked
        if ticket is None or ticket.done.is_set() or not record.inputs.reset_requested:
            return
        result = record.result
        verdict = next((e.data for e in result.events if e.kind == "reset"), None)
        accepted = bool(verdict and verdict.get("accepted"))
        reason = None if verdict is None or accepted else verdict.get("reason")
        outcome = "accepted" if accepted else "refused"
        ticket.before = before
        ticket.reply = {
            "ok": True,
            "result": outcome,
            "reason": reason,
            "before": before.value,
            "state": result.state.value,
            "causes": list(result.causes),
            "blocking": list(result.blocking),
        }
        with self._lock:
            self._pending = None
        ticket.done.set()  # the operator hears the verdict first, whatever fails below
        log.info("operator reset by %s (uid %d): %s%s", ticket.peer.user, ticket.peer.uid,
                 outcome, f" ({reason})" if reason else "")
        self._metrics.resets.labels(source="socket", result=outcome).inc()
        self._record(
            "reset_request", record.now, source="socket", user=ticket.peer.user, uid=ticket.peer.uid,
            result=outcome, reason=reason, state=result.state.value,
        )

    def abandon(self, record: TickRecord) -> None:
        """The verdict of this tick's reset could not be read: tell the operator so (tick-path).

        The core may have applied the reset; "not taken" would be a lie, so the reply says the
        verdict is unknown and where to look.
        """
        ticket = self._pending
        if ticket is None or ticket.done.is_set() or not record.inputs.reset_requested:
            return
        ticket.reply = {"ok": False, "error": "the reset's verdict could not be read (see the daemon's "
                        "log); it may have been applied: check status"}  # fmt: skip
        with self._lock:
            self._pending = None
        ticket.done.set()
