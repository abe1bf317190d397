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
    services.attach(loop, drive_setup=lambda: drives.setup_report)
    code = loop.run()
    services.stop(loop, code)

The socket thread never touches the core: it reads the snapshot the tick published, or posts a
request the loop picks up at its next tick.

The parts: :mod:`~supervisor.daemon.tick_metrics` (Prometheus per tick, loop and frame rates),
:mod:`~supervisor.daemon.status_snapshot` (what ``status`` serves),
:mod:`~supervisor.daemon.socket_reset` (an operator's reset and its verdict),
:mod:`~supervisor.daemon.reload`, :mod:`~supervisor.daemon.journal`,
:mod:`~supervisor.daemon.systemd_notify` and :mod:`~supervisor.daemon.control_socket`. This
module wires them to the loop: start, stop, and :meth:`DaemonServices.on_tick`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import signal
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from supervisor.config.schema import SupervisorConfig
from supervisor.daemon.blocking import blocking_lines, perception_section
from supervisor.daemon.config_checks import load_checked_config
from supervisor.daemon.control_socket import ControlSocketServer, PeerCredentials
from supervisor.daemon.journal import EventJournal
from supervisor.daemon.log_setup import apply_level
from supervisor.daemon.metrics import DaemonMetrics
from supervisor.daemon.paths import socket_path
from supervisor.daemon.reload import ReloadManager, ReloadOutcome, ReloadReport
from supervisor.daemon.reload_child import ValidatorChild
from supervisor.daemon.service_health import ServiceHealth
from supervisor.daemon.socket_reset import SocketResets
from supervisor.daemon.status_snapshot import StatusBoard
from supervisor.daemon.systemd_notify import SystemdNotifier
from supervisor.daemon.tick_metrics import TickMetrics
from supervisor.errors import ConfigError, ControlSocketError, DaemonStartError
from supervisor.files.journal import ReadStats, last_recorded_state
from supervisor.vocabulary import DRIVE_FAULTS, Event, State

if TYPE_CHECKING:
    from supervisor.actuation.drive_setup import SetupReport
    from supervisor.runtime.control_loop import ControlLoop, TickRecord

log = logging.getLogger(__name__)

_RELOAD_REPLY_TIMEOUT_S = 5.0
_COMMAND_JOURNAL_MIN_GAP_S = 0.5  # same action+direction: at most two journal lines per second


def load_config_here(path: Path) -> SupervisorConfig:
    """A config file as ``run`` and ``check-config`` judge it on this machine (reloads too)."""
    return load_checked_config(path)


def _file_config(path: Path | None, fallback: SupervisorConfig) -> SupervisorConfig:
    # the file without command-line or scenario overrides: what a reload compares against
    if path is None:
        return fallback
    try:
        return load_config_here(path)
    except ConfigError:
        return fallback  # changed since `run` read it; the next reload judges the new file


class DaemonServices:
    """Socket, metrics, journal, reload and sd_notify for one daemon run (see module docstring)."""

    def __init__(self, config: SupervisorConfig, config_path: Path | None, *, source: str = "",
                 simulated_drives: bool = False, validator: ValidatorChild | None = None) -> None:
        """
        Args:
            config: the config in force at start.
            config_path: the file SIGHUP / ``reload`` re-reads (None: built-in defaults).
            source: the evidence source spec, for the start record and status.
            simulated_drives: the drives are simulated in this process (``run --simulated-drives``):
                said in the start record, ``status`` and metrics, so nobody reads it as a robot.
            validator: the reload's validating child, if ``run`` started it early (else one is
                started here).
        """
        self.config = config
        self._config_path = config_path
        self._source = source
        self.simulated_drives = simulated_drives
        daemon = config.daemon
        self.journal = EventJournal(daemon.journal) if daemon.journal.enabled else None
        self.metrics = DaemonMetrics()
        self.notifier = SystemdNotifier(daemon.watchdog)
        # a reload's file is parsed in that child process, never in this one
        self.validator = validator if validator is not None else ValidatorChild()
        self.reload = ReloadManager(
            config_path, config, self._apply, loader=self.validator.validate,
            baseline=_file_config(config_path, config),
        )  # fmt: skip
        self.socket = ControlSocketServer(daemon.socket, socket_path(daemon.socket), self._handle)
        self._loop: ControlLoop | None = None
        self._drive_setup: Callable[[], SetupReport | None] = lambda: None
        self._boot_seen: dict[str, tuple[object, ...]] = {}  # side -> what was journalled of its boot
        self._metrics_bound: tuple[str, int] | None = None
        self.tick_metrics = TickMetrics(self.metrics)
        self.board = StatusBoard()
        self.resets = SocketResets(self.metrics, self._record)
        self.health = ServiceHealth(on_change=lambda: self.notifier.status(self._status_line()))
        # cumulative counts of what others can cause, per source (metrics ``remote_events``, status)
        self.remote_counters: dict[str, Callable[[], Mapping[str, int]]] = {
            "control_socket": lambda: {
                **dataclasses.asdict(self.socket.counters), "served": self.socket.served,
            },
        }
        self._started_wall = time.time()
        self._state: State = State.ESTOP
        self._last_cause: str | None = "startup"
        self._last_command_key: tuple[object, ...] | None = None
        self._last_command_journal_t = -math.inf
        self._journal_was_healthy = True
        self._journal_stop_requested = False
        self._hup_installed = False
        self._stopped = False
        self._reload_refused = False
        # what layers above the runtime add (the incident recorder): socket commands by name,
        # answered on the socket thread, and status sections; each must return at once
        self.commands: dict[str, Callable[[PeerCredentials], dict[str, object]]] = {}
        self.status_sections: dict[str, Callable[[], object]] = {}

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
            read = ReadStats()
            previous = last_recorded_state(self.journal.dir, read)
            if read.summary() is not None:  # counted, never fatal: the daemon boots latched anyway
                log.warning("journal %s: %s", self.journal.dir, read.summary())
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
            simulated_drives=self.simulated_drives,
        )
        self.metrics.simulated_drives.set(1 if self.simulated_drives else 0)
        self._metrics_bound = self.metrics.serve(self.config.daemon.metrics)
        if self._config_path is not None:  # set-up path: a reload need not wait for its imports
            try:
                self.validator.start()
            except ConfigError as exc:  # a reload will try again (and say so if it cannot)
                log.error("config reload validator not started: %s", "; ".join(exc.errors))
        self._install_sighup()
        self.notifier.status("starting")

    def attach(self, loop: ControlLoop, drive_setup: Callable[[], SetupReport | None] | None = None) -> None:
        """Bind to the loop whose hooks resets, reloads and journal stops use.

        ``drive_setup``: where the drives' boot stands now (``DriveBus.setup_report``: each
        drive boots on threads of its own, and again after a reboot). What it set and read back
        is journalled now (``drive_config``), every change of a drive's boot phase later
        (``drive_boot``); ``status`` and the metrics show the phases.
        """
        self._loop = loop
        if self not in loop.observers:
            loop.observers.append(self)
        self.remote_counters["can"] = lambda: loop.drives.counters
        if drive_setup is not None:
            self._drive_setup = drive_setup
        report = self._drive_setup()
        if report is not None:
            self._record("drive_config", None, **report.as_dict())
            self._watch_boot(report, None)

    def _watch_boot(self, report: SetupReport | None, t: float | None) -> None:
        """Journal and count each change of a drive's boot phase (not each object configured)."""
        if report is None:
            return
        for view in report.phases:
            seen = (view.phase, view.configurations, view.cause, view.text if view.phase == "refused" else "")
            if self._boot_seen.get(view.side) == seen:
                continue
            self._boot_seen[view.side] = seen
            self.metrics.set_drive_boot(view.side, view.phase, view.configurations)
            self._record("drive_boot", t, side=view.side, **view.as_dict())
            if view.phase == "configured" and view.configurations > 1:  # configured again: what it set
                self._record("drive_config", t, **report.as_dict())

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
        self.validator.close()
        if self.journal is not None:
            self.journal.close()

    def _install_sighup(self) -> None:
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGHUP, lambda _sig, _frame: self.reload.request("sighup"))
            self._hup_installed = True

    # --- tick path -------------------------------------------------------------------------
    def on_tick(self, record: TickRecord) -> None:
        """Journal, metrics, status, watchdog, READY and reload for one finished tick. Tick-path.

        Each service's share is its own duty (:mod:`~supervisor.daemon.service_health`): one
        that fails is counted and reported, and the others, the watchdog ping last, still run.
        """
        result = record.result
        now = record.now
        duty = self.health.run
        before, self._state = self._state, result.state
        if not duty("reset", self.resets.finish, record, before):  # first: the operator waits
            self.resets.abandon(record)
        for event in result.events:
            duty("journal", self._on_event, event)
        duty("metrics", self.tick_metrics.observe, record, self._loop, self.journal)
        if not self.notifier.is_ready and not (record.feedback.faults & DRIVE_FAULTS):
            duty("ready", self._announce_ready, now)
        duty("reload", self._poll_reload, result.state, now)
        if self.board.due(now, self.config.daemon.status_interval_s) or result.events:
            if duty("status", self.board.publish, record, self._loop, self._last_cause, self.tick_metrics):
                self.board.failed = None
            else:
                self.board.failed = self.health.failing.get("status")
            duty("metrics", self._remote_metrics)
        duty("journal", self._watch_boot, self._drive_setup(), now)
        duty("journal", self._check_journal)
        duty("services", self._check_threads)
        self.notifier.tick(now, self._status_line())  # the loop runs: WATCHDOG=1, whatever failed

    def _poll_reload(self, state: State, now: float) -> None:
        for report in self.reload.poll(state):
            self._on_reload(report, now)

    def _remote_metrics(self) -> None:
        for source, counts in self.remote_counts().items():
            self.metrics.set_remote(source, counts)

    def remote_counts(self) -> dict[str, dict[str, int]]:
        """What each remote-facing source has counted so far (thread-safe reads of counters)."""
        return {source: dict(read()) for source, read in self.remote_counters.items()}

    def _check_threads(self) -> None:
        # a server thread that died anyway (they catch everything per turn) is a fault we see
        if not self.socket.alive and "control_socket" not in self.health.failing:
            self.health.fail("control_socket", "the control socket thread died")
            self._record("service_failure", None, service="control_socket", error="thread died")
        server = self.metrics.server
        if server is not None and not server.alive and "metrics_endpoint" not in self.health.failing:
            self.health.fail("metrics_endpoint", "the metrics endpoint thread died")
            self._record("service_failure", None, service="metrics_endpoint", error="thread died")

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
        return line + self.health.status_suffix()

    def _metrics_endpoint(self) -> str | None:
        if self._metrics_bound is None:
            return None
        return f"http://{self._metrics_bound[0]}:{self._metrics_bound[1]}/metrics"

    def status(self) -> dict[str, object]:
        """The newest status snapshot plus daemon-level facts (thread-safe).

        While the snapshot cannot be built, the reply says so (``ok: false``) instead of
        serving the last state it had: an operator must never read a stale state as current.
        """
        failed = self.board.failed
        if failed is not None:
            return {"ok": False, "error": f"status unavailable: {failed} (see the daemon's log)",
                    "status_line": self._status_line(), "services": self.health.as_dict()}  # fmt: skip
        snapshot = self.board.get()
        journal = self.journal.health() if self.journal is not None else None
        report = self._drive_setup()  # the boot threads' snapshot, under their locks only
        snapshot.update(
            ok=True,
            pid=os.getpid(),
            uptime_s=round(time.time() - self._started_wall, 1),
            config=str(self._config_path or "built-in defaults"),
            source=self._source,
            simulated_drives=self.simulated_drives,
            ready=self.notifier.is_ready,
            status_line=self._status_line(),
            metrics=self._metrics_endpoint(),
            journal=None if journal is None else {
                "healthy": journal.healthy, "path": journal.path, "written": journal.written,
                "errors": journal.errors, "lost": journal.lost, "last_error": journal.last_error,
            },
            last_reload=self.reload.last.as_dict() if self.reload.last else None,
            drive_setup=None if report is None else report.as_dict(),
            drive_boot=None if report is None else report.phases_dict(),
            reload_pending=self.reload.pending,
            remote=self.remote_counts(),
            services=self.health.as_dict(),
        )
        for name, section in self.status_sections.items():
            snapshot[name] = section()
        snapshot["perception"] = self._perception()
        snapshot["why"] = blocking_lines(snapshot)  # the blocking causes, each with what holds it
        return snapshot

    def _perception(self) -> dict[str, object] | None:
        return None if self._loop is None else perception_section(self._loop.source)

    # --- socket thread ---------------------------------------------------------------------
    def _handle(self, request: dict[str, object], peer: PeerCredentials) -> dict[str, object]:
        cmd = request.get("cmd")
        if cmd == "status":
            return self.status()
        if cmd == "reset":
            reply = self.resets.request(peer, self._loop)
            if reply.get("result") == "refused":  # what blocks it, with its numbers, first
                verdict = {"blocking": reply.get("blocking"), "perception": self._perception()}
                reply["why"] = blocking_lines({**self.board.get(), **verdict})
            return reply
        if cmd == "reload":
            generation = self.reload.request(f"socket:{peer.user}")
            report = self.reload.wait_verdict(generation, _RELOAD_REPLY_TIMEOUT_S)
            if report is None:
                return {"ok": False, "error": "no verdict within 5 s (is the control loop running?)"}
            return {"ok": report.outcome is not ReloadOutcome.REFUSED, **report.as_dict()}
        extra = self.commands.get(str(cmd))
        if extra is not None:
            return extra(peer)
        known = ", ".join(["status", "reset", "reload", *self.commands])
        return {"ok": False, "error": f"unknown command {cmd!r} (expected one of: {known})"}

    # --- journal helper --------------------------------------------------------------------
    def _record(self, kind: str, t: float | None, **data: object) -> None:
        if self.journal is not None:
            self.journal.record(kind, t, **data)
