"""Live reload: re-read the config file, validate it off the tick, apply it only at a safe point.

Flow: SIGHUP or ``gesture-supervisor reload`` → :meth:`ReloadManager.request` (only sets a flag;
safe from a signal handler) → the next control tick starts validation in a worker thread (YAML
parsing must not delay a tick) → the tick after it finishes picks up the verdict:

* invalid file, or a change to a setting that needs a restart → **refused**; the old config stays
  in force and the errors are reported (journal, log, status, metrics);
* valid → **pending** until the state is a safe point (``idle`` or ``estop``: never in the middle of
  executing a command or homing), then **applied** through the loop's config hook.

Validation is bounded three times: the loader refuses what is not a small regular file and bounds
YAML alias expansion and parser work; the daemon's loader
(:class:`~supervisor.daemon.reload_child.ValidatorChild`) parses the file in a child process
with its own CPU, memory and wall bounds, so no GIL of the daemon is held by it; and a validation
that has no verdict after :data:`VALIDATION_TIMEOUT_S` is **refused**. One validation at a time:
a new request waits until the previous worker thread has ended (the child's wall bound ends it),
so threads never pile up. A validation thread that cannot start (``TasksMax=`` reached) is
refused likewise; nothing of this ever raises into the tick.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

from supervisor.config.schema import SupervisorConfig
from supervisor.vocabulary import State

log = logging.getLogger(__name__)

SAFE_STATES = frozenset({State.IDLE, State.ESTOP})
VALIDATION_TIMEOUT_S = 4.0  # 50 ms on a host, ~1 s in the VM; within the 5 s a `reload` waits

# settings that only take effect on a restart: the bus, the source and models, what the running
# perception pipeline was built with (the camera model, body priors, estimator and tracker that
# turn poses into distances), the daemon's own endpoints, the incident recorder and the live
# view (their threads and buffers are sized at start). The loop applies control.rate_hz and
# the core the gesture map and zones itself. A reload that changes a restart-only setting is
# refused rather than applied halfway.
RESTART_ONLY_PREFIXES = (
    "can.",
    "perception.",
    "proximity.camera.",
    "proximity.body.",
    "proximity.estimator.",
    "proximity.tracking.",
    "daemon.socket.",
    "daemon.metrics.",
    "daemon.journal.",
    "daemon.watchdog.",
    "daemon.log.format",
    "ros2.",
    "recorder.",
    "live_view.",
)


class ReloadOutcome(StrEnum):
    """Where a reload request ended."""

    APPLIED = "applied"
    REFUSED = "refused"
    PENDING = "pending"  # valid, waiting for a safe point
    UNCHANGED = "unchanged"  # valid and identical to the config in force


@dataclass(frozen=True, slots=True)
class ReloadReport:
    """The verdict on one reload request (for status, journal and the ``reload`` command)."""

    outcome: ReloadOutcome
    source: str
    errors: tuple[str, ...] = ()
    changed: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, object]:
        return {
            "outcome": self.outcome.value,
            "source": self.source,
            "errors": list(self.errors),
            "changed": list(self.changed),
        }


def _leaves(value: object, prefix: str = "") -> Iterator[tuple[str, object]]:
    if isinstance(value, Mapping):
        for key, item in value.items():
            yield from _leaves(item, f"{prefix}{key}.")
    else:
        yield prefix.rstrip("."), value


def changed_paths(old: SupervisorConfig, new: SupervisorConfig) -> tuple[str, ...]:
    """Dotted paths of every leaf setting that differs between two configs."""
    old_leaves = dict(_leaves(old.model_dump(mode="json")))
    new_leaves = dict(_leaves(new.model_dump(mode="json")))
    keys = sorted(set(old_leaves) | set(new_leaves))
    return tuple(k for k in keys if old_leaves.get(k) != new_leaves.get(k))


def restart_only(paths: tuple[str, ...]) -> tuple[str, ...]:
    """The subset of ``paths`` that cannot change without a restart."""
    return tuple(
        p for p in paths if any(p == x.rstrip(".") or p.startswith(x) for x in RESTART_ONLY_PREFIXES)
    )


Loader = Callable[[Path], SupervisorConfig]


def _keep_restart_only(new: SupervisorConfig, current: SupervisorConfig) -> SupervisorConfig:
    """``new`` with every restart-only setting taken from ``current`` (unchanged in the file)."""
    daemon = new.daemon.model_copy(update={
        "socket": current.daemon.socket, "metrics": current.daemon.metrics,
        "journal": current.daemon.journal, "watchdog": current.daemon.watchdog,
        "log": new.daemon.log.model_copy(update={"format": current.daemon.log.format}),
    })  # fmt: skip
    return new.model_copy(update={"can": current.can, "perception": current.perception, "daemon": daemon,
                                  "recorder": current.recorder, "live_view": current.live_view})


def _config_errors(exc: Exception) -> tuple[str, ...]:
    errors = getattr(exc, "errors", None)
    if isinstance(errors, list) and errors:
        return tuple(str(e) for e in errors)
    return (str(exc) or type(exc).__name__,)


@dataclass(slots=True)
class _Validation:
    source: str
    thread: threading.Thread
    deadline: float
    result: SupervisorConfig | None = None
    errors: tuple[str, ...] = ()
    done: threading.Event = field(default_factory=threading.Event)


class ReloadManager:
    """Owns the reload state machine; driven by :meth:`poll` once per control tick."""

    def __init__(
        self,
        path: Path | None,
        current: SupervisorConfig,
        apply: Callable[[SupervisorConfig], None],
        loader: Loader,
        baseline: SupervisorConfig | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """
        Args:
            path: the config file to re-read; ``None`` (built-in defaults) refuses every reload.
            current: the config in force (the file plus command-line overrides such as
                ``--channel``).
            clock: monotonic seconds, for the validation deadline.
            apply: called from the tick at a safe point with the new config (the loop's hook).
            loader: file → validated config; raises (``ConfigError``) on a bad file.
            baseline: the file as it was when ``current`` was built from it; a reload compares
                file with file, so command-line overrides never count as a change.
        """
        self._path = path
        self.current = current
        self._baseline = baseline if baseline is not None else current
        self._apply = apply
        self._loader = loader
        self._clock = clock
        self._requested: str | None = None
        self._validation: _Validation | None = None
        self._pending: SupervisorConfig | None = None
        self._pending_changed: tuple[str, ...] = ()
        self._pending_file = current
        self.last: ReloadReport | None = None
        self._verdict_ready = threading.Condition()
        self._generation = 0
        self._worker: threading.Thread | None = None  # the newest validation thread

    @property
    def pending(self) -> bool:
        """A valid config waits for a safe point."""
        return self._pending is not None

    def request(self, source: str) -> int:
        """Ask for a reload (signal-handler and thread safe: only stores a flag).

        Returns:
            A generation number; :meth:`wait_verdict` waits for a verdict newer than it.
        """
        self._requested = source
        return self._generation

    def wait_verdict(self, after_generation: int, timeout_s: float) -> ReloadReport | None:
        """Block (not in the tick!) until a verdict newer than ``after_generation`` exists."""
        with self._verdict_ready:
            self._verdict_ready.wait_for(lambda: self._generation > after_generation, timeout_s)
            return self.last if self._generation > after_generation else None

    def poll(self, state: State) -> list[ReloadReport]:
        """Advance the reload: start validation, collect its verdict, apply at a safe point.

        Tick-path: never blocks (validation runs in its own thread).

        Returns:
            Verdicts reached at this tick (to journal, log and count).
        """
        reports: list[ReloadReport] = []
        if self._requested is not None and self._validation is None and not self._worker_busy():
            source, self._requested = self._requested, None
            failed = self._start_validation(source)
            if failed is not None:
                return [self._publish(failed)]
        validation = self._validation
        if validation is not None and not validation.done.is_set() and self._clock() >= validation.deadline:
            self._validation = None  # refused; its result is ignored, the next waits for its thread
            log.error("config reload: no verdict within %g s; refused", VALIDATION_TIMEOUT_S)
            error = f"validation did not finish within {VALIDATION_TIMEOUT_S:g} s; the old config stays"
            return [self._publish(ReloadReport(ReloadOutcome.REFUSED, validation.source, (error,)))]
        if validation is not None and validation.done.is_set():
            self._validation = None
            report = self._judge(validation)
            if report.outcome is ReloadOutcome.PENDING and state in SAFE_STATES:
                report = self._apply_pending(validation.source)
            reports.append(self._publish(report))
        elif self._pending is not None and state in SAFE_STATES:
            reports.append(self._publish(self._apply_pending("safe_point")))
        return reports

    def _worker_busy(self) -> bool:
        worker = self._worker
        return worker is not None and worker.is_alive()

    def _apply_pending(self, source: str) -> ReloadReport:
        assert self._pending is not None
        new, self._pending = self._pending, None
        self._apply(new)
        self.current = new
        self._baseline = self._pending_file
        return ReloadReport(ReloadOutcome.APPLIED, source, (), self._pending_changed)

    def _start_validation(self, source: str) -> ReloadReport | None:
        """Start the validation thread; a refusal when it cannot start."""
        path = self._path

        def work() -> None:
            try:
                if path is None:
                    raise ValueError("the daemon runs on built-in defaults (no --config); nothing to reload")
                validation.result = self._loader(path)
            except Exception as exc:  # ConfigError or anything a broken file can raise
                validation.errors = _config_errors(exc)
            finally:
                validation.done.set()

        thread = threading.Thread(target=work, name="config-reload", daemon=True)
        validation = _Validation(source, thread, self._clock() + VALIDATION_TIMEOUT_S)
        try:
            thread.start()
        except RuntimeError as exc:  # "can't start new thread": the task limit is reached
            log.error("config reload: cannot start the validation thread: %s", exc)
            error = f"cannot start the validation thread ({exc}); the old config stays"
            return ReloadReport(ReloadOutcome.REFUSED, source, (error,))
        self._validation = validation
        self._worker = thread
        return None

    def _judge(self, validation: _Validation) -> ReloadReport:
        new_file = validation.result
        if new_file is None:
            return ReloadReport(ReloadOutcome.REFUSED, validation.source, validation.errors)
        blocked = restart_only(changed_paths(self._baseline, new_file))
        if blocked:
            errors = tuple(f"{p}: changing this needs a restart" for p in blocked)
            return ReloadReport(ReloadOutcome.REFUSED, validation.source, errors, blocked)
        new = _keep_restart_only(new_file, self.current)  # the overrides in force stay
        changed = changed_paths(self.current, new)
        if not changed:
            self._pending = None
            return ReloadReport(ReloadOutcome.UNCHANGED, validation.source)
        self._pending = new  # a newer valid file replaces an older pending one
        self._pending_file = new_file
        self._pending_changed = changed
        return ReloadReport(ReloadOutcome.PENDING, validation.source, (), changed)

    def _publish(self, report: ReloadReport) -> ReloadReport:
        with self._verdict_ready:
            self.last = report
            self._generation += 1
            self._verdict_ready.notify_all()
        return report
