"""Everything that makes the control loop an operable daemon, behind one loop observer.

:class:`DaemonServices` owns the control socket, the metrics endpoint, the event journal, the
reload manager and the systemd notifier. It uses only the hooks the
:class:`~supervisor.runtime.control_loop.ControlLoop` offers:

* it is one of the loop's ``observers``: :meth:`~DaemonServices.on_tick` runs in the loop thread
  after each tick's frames are written (journal, metrics, status snapshot, WATCHDOG=1, READY=1
  once the drives are up, reload verdicts);
* an operator's ``reset`` becomes :meth:`ControlLoop.request_reset` (one tick of
  ``reset_requested``; the core applies its usual conditions and never restarts motion);
* an accepted reload becomes :meth:`ControlLoop.request_config` (swapped at a safe point);
* ``stop_on_journal_failure`` becomes :meth:`ControlLoop.request_stop` (quick stop, exit 1).

Use (the ``run`` command)::

    services = DaemonServices(config, config_path, source=spec)
    services.start()                      # DaemonStartError: refuse to run
    loop = ControlLoop(config, source, drives, observers=[services])
    services.attach(loop)
    code = loop.run()
    services.stop(loop, code)

The socket thread never touches the core: it reads the snapshot the tick published, or posts a
request the loop picks up at its next tick.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from supervisor.config.loader import load_config
from supervisor.config.schema import SupervisorConfig
from supervisor.errors import ConfigError, ControlSocketError, DaemonStartError
from supervisor.runtime.control_socket import ControlSocketServer, PeerCredentials
from supervisor.runtime.journal import EventJournal, last_recorded_state
from supervisor.runtime.log_setup import apply_level
from supervisor.runtime.metrics import DaemonMetrics
from supervisor.runtime.paths import socket_path
from supervisor.runtime.reload import ReloadManager, ReloadOutcome, ReloadReport
from supervisor.runtime.systemd_notify import SystemdNotifier
from supervisor.vocabulary import Event, Fault, State

if TYPE_CHECKING:
    from supervisor.runtime.control_loop import ControlLoop, TickRecord

log = logging.getLogger(__name__)

_RESET_REPLY_TIMEOUT_S = 2.0
_RELOAD_REPLY_TIMEOUT_S = 5.0
_COMMAND_JOURNAL_MIN_GAP_S = 0.5  # same action+direction: at most two journal lines per second
_RATE_WINDOW_S = 1.0
_DRIVE_FAULTS = frozenset({Fault.BUS_ERROR, Fault.DRIVE_FAULT, Fault.DRIVE_HEARTBEAT_LOST})
_EVENT_LEVELS = {"transition": logging.INFO, "fault": logging.WARNING, "fault_cleared": logging.INFO,
                 "reset": logging.INFO, "latch_cleared": logging.INFO}  # fmt: skip


def _file_config(path: Path | None, fallback: SupervisorConfig) -> SupervisorConfig:
    # the file without command-line or scenario overrides: what a reload compares against
    if path is None:
        return fallback
    try:
        return load_config(path)
    except ConfigError:
        return fallback  # changed since `run` read it; the next reload judges the new file



@dataclass(slots=True)
class _ResetTicket:
    peer: PeerCredentials
    before: State | None = None
    reply: dict[str, object] | None = None
    done: threading.Event = field(default_factory=threading.Event)


class _RateMeter:
    """Events per second over windows of ``_RATE_WINDOW_S`` (tick-path, O(1))."""

    def __init__(self) -> None:
        self._start: float | None = None
        self._count = 0
        self.rate = 0.0

    def tick(self, now: float, happened: bool = True) -> None:
        if self._start is None:
            self._start = now
        if happened:
            self._count += 1
        elapsed = now - self._start
        if elapsed >= _RATE_WINDOW_S:
            self.rate = self._count / elapsed
            self._start, self._count = now, 0


class DaemonServices:
    """Socket, metrics, journal, reload and sd_notify for one daemon run (see module docstring)."""

    def __init__(self, config: SupervisorConfig, config_path: Path | None, *, source: str = "") -> None:
        """
        Args:
            config: the config in force at start.
            config_path: the file SIGHUP / ``reload`` re-reads (None: built-in defaults).
            source: the evidence source spec, for the start record and status.
        """
        self.config = config
        self._config_path = config_path
        self._source = source
        daemon = config.daemon
        self.journal = EventJournal(daemon.journal) if daemon.journal.enabled else None
        self.metrics = DaemonMetrics()
        self.notifier = SystemdNotifier(daemon.watchdog)
        self.reload = ReloadManager(
            config_path, config, self._apply, loader=load_config, baseline=_file_config(config_path, config)
        )
        self.socket = ControlSocketServer(daemon.socket, socket_path(daemon.socket), self._handle)
        self._loop: ControlLoop | None = None
        self._metrics_bound: tuple[str, int] | None = None
        self._lock = threading.Lock()
        self._snapshot: dict[str, object] = {"state": State.ESTOP.value, "cause": "startup"}
        self._reset: _ResetTicket | None = None
        self._started_wall = time.time()
        self._last_snapshot_t = -math.inf
        self._state: State = State.ESTOP
        self._last_cause: str | None = "startup"
        self._loop_rate = _RateMeter()
        self._frame_rate = _RateMeter()
        self._last_evidence_t: float | None = None
        self._last_command_key: tuple[object, ...] | None = None
        self._last_command_journal_t = -math.inf
        self._journal_was_healthy = True
        self._journal_stop_requested = False
        self._hup_installed = False
        self._stopped = False
        self._reload_refused = False

    # --- set-up path -----------------------------------------------------------------------
    def start(self) -> None:
        """Start socket, journal and metrics; log and journal the last recorded state.

        Raises:
            DaemonStartError: the control socket cannot be created.
        """
        try:
            self.socket.start()
        except ControlSocketError as exc:
            raise DaemonStartError(str(exc)) from None
        previous = None
        if self.journal is not None:
            previous = last_recorded_state(self.journal.dir)
            self.journal.start()
        if previous is not None:
            log.info(
                "last recorded state: %s (%s) at %s; booting latched (startup) regardless",
                previous.get("state"), previous.get("cause"), previous.get("ts"),
            )
        else:
            log.info("no previous state in the journal; booting latched (startup)")
        self._record(
            "start", None, pid=os.getpid(), config=str(self._config_path or "built-in defaults"),
            source=self._source, state=State.ESTOP.value, cause="startup", previous=previous,
        )
        self._metrics_bound = self.metrics.serve(self.config.daemon.metrics)
        self._install_sighup()
        self.notifier.status("starting")

    def attach(self, loop: ControlLoop) -> None:
        """Bind to the loop whose hooks resets, reloads and journal stops use."""
        self._loop = loop
        if self not in loop.observers:
            loop.observers.append(self)

    def stop(self, loop: ControlLoop | None, exit_code: int) -> None:
        """Journal the stop and close everything (idempotent; call it from ``finally``)."""
        if self._stopped:
            return
        self._stopped = True
        reason = (loop.exit_reason if loop is not None else None) or ("error" if exit_code else "stopped")
        self.notifier.stopping(f"stopping: {reason}")
        self._record("stop", None, state=self._state.value, cause=reason, exit_code=exit_code)
        log.info("daemon stopping: %s (state %s, exit %d)", reason, self._state.value, exit_code)
        if self._hup_installed:
            signal.signal(signal.SIGHUP, signal.SIG_DFL)
            self._hup_installed = False
        self.socket.close()
        self.metrics.close()
        if self.journal is not None:
            self.journal.close()

    def _install_sighup(self) -> None:
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGHUP, lambda _sig, _frame: self.reload.request("sighup"))
            self._hup_installed = True

    # --- tick path -------------------------------------------------------------------------
    def on_tick(self, record: TickRecord) -> None:
        """Journal, metrics, status, watchdog, READY and reload for one finished tick. Tick-path."""
        result = record.result
        now = record.now
        for event in result.events:
            self._on_event(event)
        self._finish_reset(record)
        self._state = result.state
        self._observe(record)
        if not self.notifier.is_ready and not (record.feedback.faults & _DRIVE_FAULTS):
            self._announce_ready(now)
        for report in self.reload.poll(result.state):
            self._on_reload(report, now)
        if now - self._last_snapshot_t >= self.config.daemon.status_interval_s or result.events:
            self._publish_snapshot(record)
        self.notifier.tick(now, self._status_line())
        self._check_journal()

    def _announce_ready(self, now: float) -> None:
        # bus open, source and models loaded before the loop; the drives answer now
        self.metrics.up.set(1)
        self.notifier.ready(self._status_line())
        self._record("ready", now, metrics=self._metrics_endpoint(), socket=str(self.socket.path))

    def _on_event(self, event: Event) -> None:
        data = event.data
        if event.kind == "transition":
            self._last_cause = str(data.get("cause"))
            to = str(data.get("to"))
            self.metrics.transitions.labels(to=to, cause=self._last_cause).inc()
            if to == State.ESTOP.value:
                self.metrics.estops.labels(cause=self._last_cause).inc()
        if event.kind == "command" and not self._journal_command(data, event.t):
            return
        # the loop already logs transitions, faults and resets; the journal gets every event
        self._record(event.kind, event.t, **data)

    def _journal_command(self, data: Mapping[str, object], t: float) -> bool:
        # speed scale changes with every frame while someone walks in the warning zone: journal
        # a changed action/direction at once, a changed value at most every 0.5 s
        key = (data.get("action"), data.get("direction"))
        if key == self._last_command_key and t - self._last_command_journal_t < _COMMAND_JOURNAL_MIN_GAP_S:
            return False
        self._last_command_key = key
        self._last_command_journal_t = t
        return True

    def _observe(self, record: TickRecord) -> None:
        m = self.metrics
        result = record.result
        inputs = record.inputs
        m.state.state(result.state.value)
        m.speed_scale.set(result.speed_scale)
        m.persons.set(len(inputs.persons))
        m.nearest_person.set(min((p.distance_m for p in inputs.persons), default=math.nan))
        m.set_faults((f.value for f in inputs.faults), (f.value for f in Fault))
        self._loop_rate.tick(record.now)
        m.loop_rate.set(self._loop_rate.rate)
        wall_now = time.monotonic()
        m.latency.labels(stage="tick_to_bus").observe(max(0.0, wall_now - record.now))
        for stage, seconds in record.stage_s:
            m.latency.labels(stage=stage).observe(seconds)
        evidence_t = inputs.evidence_t
        new_frame = evidence_t is not None and evidence_t != self._last_evidence_t
        self._last_evidence_t = evidence_t
        self._frame_rate.tick(record.now, new_frame)
        m.frame_rate.set(self._frame_rate.rate)
        if new_frame and evidence_t is not None:
            m.latency.labels(stage="capture_to_bus").observe(max(0.0, wall_now - evidence_t))
            self._observe_camera(new_frame)
        loop = self._loop
        if loop is not None:
            m.set_total(m.tick_overruns, loop.overruns, "overruns")
            counters = loop.drives.counters
            m.set_total(m.can_errors, counters.get("tx_errors", 0) + counters.get("rx_errors", 0), "can")
        for drive in record.feedback.drives:
            age = drive.heartbeat_age_s
            m.heartbeat_age.labels(node=str(drive.node_id)).set(math.inf if age is None else age)
        if self.journal is not None:
            health = self.journal.health()
            m.set_total(m.journal_errors, health.errors, "journal_errors")
            m.set_total(m.journal_lost, health.lost, "journal_lost")
            m.journal_healthy.set(1 if health.healthy else 0)

    def _observe_camera(self, new_frame: bool) -> None:
        # the camera source knows its own stages (decode, hand, pose, ...) and drops
        stats_fn = getattr(self._loop.source, "stats", None) if self._loop is not None else None
        if not callable(stats_fn):
            return
        stats = stats_fn()
        m = self.metrics
        m.set_total(m.frames_dropped, getattr(stats, "dropped", 0), "frames_dropped")
        latency = getattr(stats, "last_latency_s", None)
        if latency is not None:
            m.latency.labels(stage="capture_to_perception").observe(latency)
        timings = getattr(stats, "last_timings_s", None) or {}
        if new_frame and timings:
            m.latency.labels(stage="perception").observe(sum(timings.values()))

    def _check_journal(self) -> None:
        if self.journal is None:
            return
        healthy = self.journal.healthy
        if healthy != self._journal_was_healthy:
            self._journal_was_healthy = healthy
            self.notifier.status(self._status_line())
        stop = self.config.daemon.journal.stop_on_journal_failure
        if not healthy and stop and not self._journal_stop_requested and self._loop is not None:
            self._journal_stop_requested = True
            log.error("journal %s cannot be written and stop_on_journal_failure is set: stopping",
                      self.journal.path)
            self._loop.request_stop("journal_failure", exit_code=1)  # a failure: systemd sees it

    def _finish_reset(self, record: TickRecord) -> None:
        ticket = self._reset
        # the first tick that carried reset_requested after the operator asked
        if ticket is None or ticket.done.is_set() or not record.inputs.reset_requested:
            return
        result = record.result
        verdict = next((e.data for e in result.events if e.kind == "reset"), None)
        accepted = bool(verdict and verdict.get("accepted"))
        reason = None if verdict is None or accepted else verdict.get("reason")
        outcome = "accepted" if accepted else "refused"
        ticket.before = self._state
        ticket.reply = {
            "ok": True,
            "result": outcome,
            "reason": reason,
            "before": self._state.value,
            "state": result.state.value,
            "causes": list(result.causes),
        }
        self.metrics.resets.labels(source="socket", result=outcome).inc()
        self._record(
            "reset_request", record.now, source="socket", user=ticket.peer.user, uid=ticket.peer.uid,
            result=outcome, reason=reason, state=result.state.value,
        )
        log.info("operator reset by %s (uid %d): %s%s", ticket.peer.user, ticket.peer.uid,
                 outcome, f" ({reason})" if reason else "")
        with self._lock:
            self._reset = None
        ticket.done.set()

    def _on_reload(self, report: ReloadReport, now: float) -> None:
        self.metrics.reloads.labels(result=report.outcome.value).inc()
        self._record("reload", now, **report.as_dict())
        self._reload_refused = report.outcome is ReloadOutcome.REFUSED
        if report.outcome is ReloadOutcome.REFUSED:
            log.error("reload refused (%s); the old config stays in force: %s",
                      report.source, "; ".join(report.errors))
            self.notifier.status(self._status_line())
        else:
            log.info("reload %s (%s): %s", report.outcome.value, report.source,
                     ", ".join(report.changed) or "no change")

    def _apply(self, new: SupervisorConfig) -> None:
        # called from on_tick at a safe point; the loop swaps config and core at its next tick
        if self._loop is not None:
            self._loop.request_config(new)
        self.config = new
        apply_level(new.daemon.log)

    # --- status ----------------------------------------------------------------------------
    def _status_line(self) -> str:
        cause = self._last_cause if self._state is State.ESTOP else None
        line = self._state.value + (f" ({cause})" if cause else "")
        if self.journal is not None and not self.journal.healthy:
            line += "; journal failing"
        if self._reload_refused:
            line += "; last reload refused (old config in force)"
        return line

    def _metrics_endpoint(self) -> str | None:
        if self._metrics_bound is None:
            return None
        return f"http://{self._metrics_bound[0]}:{self._metrics_bound[1]}/metrics"

    def _publish_snapshot(self, record: TickRecord) -> None:
        self._last_snapshot_t = record.now
        result = record.result
        command = result.command
        inputs = record.inputs
        loop = self._loop
        snapshot: dict[str, object] = {
            "state": result.state.value,
            "cause": result.causes[0] if result.causes else (
                self._last_cause if result.state is State.ESTOP else None),
            "causes": list(result.causes),
            "faults": sorted(f.value for f in inputs.faults),
            "fault_reasons": {f.value: r for f, r in record.feedback.fault_reasons.items()},
            "command": {
                "action": command.action.value, "linear": command.linear, "angular": command.angular,
                "direction": command.direction.value if command.direction else None,
            },
            "speed_scale": round(result.speed_scale, 3),
            "persons": [
                {"distance_m": round(p.distance_m, 2), "uncertainty_m": round(p.uncertainty_m, 2)}
                for p in inputs.persons
            ],
            "drives": {
                f"node{d.node_id}": {
                    "nmt": d.nmt_state.name.lower() if d.nmt_state is not None else None,
                    "state": str(d.drive_state) if d.drive_state is not None else None,
                    "heartbeat_age_s": None if d.heartbeat_age_s is None else round(d.heartbeat_age_s, 3),
                }
                for d in record.feedback.drives
            },
            "rates": {
                "loop_hz": round(self._loop_rate.rate, 1),
                "frame_hz": round(self._frame_rate.rate, 1),
                "overruns": loop.overruns if loop is not None else 0,
            },
            "bus": dict(loop.drives.counters) if loop is not None else {},
        }
        with self._lock:
            self._snapshot = snapshot

    def status(self) -> dict[str, object]:
        """The newest status snapshot plus daemon-level facts (thread-safe)."""
        with self._lock:
            snapshot = dict(self._snapshot)
        journal = self.journal.health() if self.journal is not None else None
        snapshot.update(
            ok=True,
            pid=os.getpid(),
            uptime_s=round(time.time() - self._started_wall, 1),
            config=str(self._config_path or "built-in defaults"),
            source=self._source,
            ready=self.notifier.is_ready,
            status_line=self._status_line(),
            metrics=self._metrics_endpoint(),
            journal=None if journal is None else {
                "healthy": journal.healthy, "path": journal.path, "written": journal.written,
                "errors": journal.errors, "lost": journal.lost, "last_error": journal.last_error,
            },
            last_reload=self.reload.last.as_dict() if self.reload.last else None,
            reload_pending=self.reload.pending,
        )
        return snapshot

    # --- socket thread ---------------------------------------------------------------------
    def _handle(self, request: dict[str, object], peer: PeerCredentials) -> dict[str, object]:
        cmd = request.get("cmd")
        if cmd == "status":
            return self.status()
        if cmd == "reset":
            return self._socket_reset(peer)
        if cmd == "reload":
            generation = self.reload.request(f"socket:{peer.user}")
            report = self.reload.wait_verdict(generation, _RELOAD_REPLY_TIMEOUT_S)
            if report is None:
                return {"ok": False, "error": "no verdict within 5 s (is the control loop running?)"}
            return {"ok": report.outcome is not ReloadOutcome.REFUSED, **report.as_dict()}
        return {"ok": False, "error": f"unknown command {cmd!r} (expected status, reset or reload)"}

    def _socket_reset(self, peer: PeerCredentials) -> dict[str, object]:
        loop = self._loop
        if loop is None or loop.stopping:
            return {"ok": False, "error": "the control loop is not running"}
        ticket = _ResetTicket(peer)
        with self._lock:
            if self._reset is not None:
                return {"ok": False, "error": "another reset request is being processed"}
            self._reset = ticket
        loop.request_reset()
        if not ticket.done.wait(_RESET_REPLY_TIMEOUT_S):
            with self._lock:
                if self._reset is ticket:
                    self._reset = None
            return {"ok": False, "error": "the control loop did not take the reset (is it running?)"}
        return ticket.reply or {"ok": False, "error": "no verdict"}

    # --- journal helper --------------------------------------------------------------------
    def _record(self, kind: str, t: float | None, **data: object) -> None:
        if self.journal is not None:
            self.journal.record(kind, t, **data)
