"""The daemon's fixed-rate loop: read (drives, bus, evidence) → decide (core) → write (drives).

One :class:`ControlLoop` owns one core, one evidence source and one set of drives (anything with
the :class:`~supervisor.runtime.drives.Drives` methods; the daemon's is the CANopen ``DriveBus``).
Each tick:

1. ``drives.read(now)``: drive feedback (odometry, drive and bus faults, panel reset requests);
2. ``source.poll(now)``: the newest evidence (the loop runs at ``control.rate_hz`` whatever the
   evidence rate is);
3. ``core.step(inputs, now)``;
4. ``drives.write(result, now)``: RPDOs, EStop and SupervisorHeartbeat of this tick;
5. every observer's ``on_tick(record)``; each transition is logged once.

Each tick runs on its deadline at ``control.rate_hz``; after an overrun or a stall it runs on the
real time and the missed ticks are counted in ``overruns``, never made up in a burst. Time comes
from one :class:`Clock` at the edge (``MonotonicClock`` in the daemon, ``FakeClock``
in tests and the demo), so the loop can be stepped tick by tick with :meth:`ControlLoop.tick`.

Start-up: the evidence source is not polled until the drives report healthy (or
``startup_timeout_s`` passed); until then the core sees no evidence and stays latched, so the
drives are held stopped until the supervisor is healthy *and* reset.

Ending: :meth:`request_stop` ends the loop after the current tick with quick-stop and EStop
frames, cause ``shutdown``, and :meth:`run` returns the exit code asked for: 0 for SIGTERM/SIGINT
(in :meth:`run`) or a finished source, 1 for a failure of what is around the loop (an observer
that raised: ``observer_failed``; the journal: ``journal_failure``), so that systemd restarts the
daemon, latched. An exception from the tick's own stages (drives, source, core, a safe-point call)
ends the loop at once with quick-stop and EStop frames, cause ``internal_error``, exit code 1.
:attr:`ControlLoop.exit_reason` says which.

Hooks for the daemon services (systemd notify, control socket, metrics, journal): ``observers``
(called in the loop thread after every tick), :meth:`request_reset` (an operator reset, same
conditions as any reset), :meth:`request_remote_estop` (``TickInputs.remote_estop`` for the next
tick), :meth:`call_at_safe_point` / :meth:`request_config` (run something in the loop thread
when the core is idle or latched, e.g. swap the config). The request methods are
thread-safe.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from types import FrameType
from typing import Protocol

from supervisor.actuation.feedback import DriveFeedback
from supervisor.config.schema import SupervisorConfig
from supervisor.core.engine import SupervisorCore
from supervisor.runtime.drives import Drives, StopCause
from supervisor.runtime.evidence import EvidenceSource
from supervisor.vocabulary import DRIVE_FAULTS, EvidenceSample, State, StepResult, TickInputs

logger = logging.getLogger(__name__)

_Handler = Callable[[int, FrameType | None], object] | int | None
EXIT_OK = 0
EXIT_FAILURE = 1
# events logged once each (transitions separately); a refused reset is raised to WARNING
_EVENT_LEVELS = {"fault": logging.WARNING, "fault_cleared": logging.INFO, "reset": logging.INFO,
                 "latch_cleared": logging.INFO, "gesture_ignored": logging.INFO}  # fmt: skip
_SAFE_STATES = frozenset({State.IDLE, State.ESTOP})


class Core(Protocol):
    """What the loop needs of the decision core (``supervisor.core.engine.SupervisorCore``)."""

    def step(self, inputs: TickInputs, now: float) -> StepResult: ...

    def reconfigure(self, config: SupervisorConfig) -> None: ...


class Clock(Protocol):
    """The loop's one clock."""

    def now(self) -> float: ...

    def sleep_until(self, deadline: float, stop: threading.Event) -> None:
        """Return at ``deadline`` or as soon as ``stop`` is set."""
        ...


class MonotonicClock:
    """``time.monotonic`` (the daemon)."""

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, deadline: float, stop: threading.Event) -> None:
        delay = deadline - time.monotonic()
        if delay > 0:
            stop.wait(delay)


class FakeClock:
    """A clock that jumps to each deadline at once: runs the loop faster than real time."""

    def __init__(self, start: float = 0.0) -> None:
        self.t = start

    def now(self) -> float:
        return self.t

    def sleep_until(self, deadline: float, stop: threading.Event) -> None:
        self.t = max(self.t, deadline)


@dataclass(frozen=True, slots=True)
class TickRecord:
    """Everything one tick saw and decided (what observers receive)."""

    index: int
    now: float
    sample: EvidenceSample
    feedback: DriveFeedback
    inputs: TickInputs
    result: StepResult
    # seconds spent in each stage of this tick (perf_counter), for the latency metrics
    stage_s: tuple[tuple[str, float], ...] = ()


class LoopObserver(Protocol):
    """Called in the loop thread after each tick; must return quickly and must not raise."""

    def on_tick(self, record: TickRecord) -> None: ...


def _no_evidence() -> EvidenceSample:
    return EvidenceSample(evidence_t=None)


class ControlLoop:
    """read → decide → write at ``config.control.rate_hz`` (see the module docstring)."""

    def __init__(
        self,
        config: SupervisorConfig,
        source: EvidenceSource,
        drives: Drives,
        *,
        core: Core | None = None,
        clock: Clock | None = None,
        observers: Iterable[LoopObserver] = (),
        startup_timeout_s: float = 10.0,
        stop_when_source_finished: bool = True,
    ) -> None:
        self.config = config
        self.source = source
        self.drives = drives
        self.core: Core = core if core is not None else SupervisorCore(config)
        self.clock: Clock = clock or MonotonicClock()
        self.observers: list[LoopObserver] = list(observers)
        self.period_s = 1.0 / config.control.rate_hz
        drives.set_tick_period(self.period_s)
        self.startup_timeout_s = startup_timeout_s
        self.stop_when_source_finished = stop_when_source_finished
        self.ticks = 0
        self.overruns = 0
        self.last_record: TickRecord | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._reset_injected = False
        self._remote_estop_injected = False
        self._safe_point_calls: list[Callable[[ControlLoop], None]] = []
        self._first_tick_t: float | None = None
        self._source_started = False
        self._source_finished = False
        self._operator_hold = False
        self._last_overrun_log = float("-inf")
        self.exit_reason: str | None = None
        self._stop_exit_code = EXIT_OK

    # --- thread-safe requests -------------------------------------------------------------
    def request_stop(self, reason: str = "requested", exit_code: int = EXIT_OK) -> None:
        """End the loop after the current tick (quick stop); :meth:`run` returns ``exit_code``."""
        self.exit_reason = self.exit_reason or reason
        self._stop_exit_code = max(self._stop_exit_code, exit_code)
        self._stop.set()

    def request_reset(self) -> None:
        """An operator reset for the next tick (the core applies the usual conditions)."""
        with self._lock:
            self._reset_injected = True

    def request_remote_estop(self) -> None:
        """A remote e-stop (ROS 2 ``estop``) for the next tick; the core latches ``remote_estop``."""
        with self._lock:
            self._remote_estop_injected = True

    def call_at_safe_point(self, fn: Callable[[ControlLoop], None]) -> None:
        """Run ``fn(loop)`` in the loop thread at the start of the first tick in idle or e-stop."""
        with self._lock:
            self._safe_point_calls.append(fn)

    def request_config(self, config: SupervisorConfig, on_applied: Callable[[], None] | None = None) -> None:
        """Swap the config at a safe point (idle or e-stop).

        The core keeps its state, latches, gesture holds and start pose
        (:meth:`SupervisorCore.reconfigure`): a reload neither restarts motion nor clears a latch,
        and ``home`` still returns to where the robot started. The ``can:`` section is not
        re-applied to the open bus (that needs a restart).
        """

        def _swap(loop: ControlLoop) -> None:
            if config.can != loop.config.can:
                logger.warning("config reload: the can section changed; it takes effect on restart")
            loop.config = config
            loop.core.reconfigure(config)
            loop.period_s = 1.0 / config.control.rate_hz
            loop.drives.set_tick_period(loop.period_s)
            logger.info("config applied at a safe point; state, latches and start pose kept")
            if on_applied is not None:
                on_applied()

        self.call_at_safe_point(_swap)

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    # --- one tick -------------------------------------------------------------------------
    def tick(self, now: float) -> TickRecord:
        """Run one tick at ``now`` (tick path). Exceptions propagate to :meth:`run`."""
        if self._first_tick_t is None:
            self._first_tick_t = now
        self._run_safe_point_calls()
        t0 = time.perf_counter()
        feedback = self.drives.read(now)
        t1 = time.perf_counter()
        sample = self._poll_source(feedback, now)
        t2 = time.perf_counter()
        with self._lock:
            injected, self._reset_injected = self._reset_injected, False
            remote_estop, self._remote_estop_injected = self._remote_estop_injected, False
        inputs = TickInputs(
            evidence_t=sample.evidence_t,
            hand=sample.hand,
            persons=sample.persons,
            persons_t=sample.persons_t,
            faults=sample.faults | feedback.faults,
            reset_requested=feedback.reset_requested or sample.reset_requested or injected,
            odometry=feedback.odometry,
            remote_estop=remote_estop,
        )
        t3 = time.perf_counter()
        result = self.core.step(inputs, now)
        t4 = time.perf_counter()
        self.drives.write(result, now)
        stages = (("bus_read", t1 - t0), ("source_poll", t2 - t1), ("core", t4 - t3),
                  ("bus_write", time.perf_counter() - t4))  # fmt: skip
        self._hint_operator_hold(result.state)
        record = TickRecord(self.ticks, now, sample, feedback, inputs, result, stages)
        self.ticks += 1
        self.last_record = record
        self._log_events(result)
        for observer in list(self.observers):
            try:
                observer.on_tick(record)
            except Exception:
                self._observer_failed(observer)
        if sample.finished and not self._source_finished:
            self._source_finished = True
            logger.info("evidence source finished")
            if self.stop_when_source_finished:
                self.request_stop("source finished")
        return record

    def _observer_failed(self, observer: LoopObserver) -> None:
        # An observer contains its own failures (the daemon's services do, per duty: see
        # daemon/service_health.py); one that raises anyway is a bug with unknown effects on
        # status, journal and watchdog. It is not silently dropped: the loop stops after this
        # tick (quick stop and EStop frames, cause shutdown), exit 1, and systemd restarts the
        # daemon latched.
        logger.exception("loop observer %r failed; stopping (exit 1)", observer)
        self.observers.remove(observer)
        self.request_stop("observer_failed", exit_code=EXIT_FAILURE)

    def _hint_operator_hold(self, state: State) -> None:
        # a camera source keeps the commanding operator's hand while a command runs
        hold = state in (State.EXECUTING, State.HOME)
        if hold != self._operator_hold:
            self._operator_hold = hold
            hint = getattr(self.source, "set_operator_hold", None)
            if callable(hint):
                hint(hold)

    def _run_safe_point_calls(self) -> None:
        record = self.last_record
        if record is not None and record.result.state not in _SAFE_STATES:
            return
        with self._lock:
            calls, self._safe_point_calls = self._safe_point_calls, []
        for fn in calls:
            fn(self)

    def _poll_source(self, feedback: DriveFeedback, now: float) -> EvidenceSample:
        if not self._source_started:
            healthy = not (feedback.faults & DRIVE_FAULTS)
            waited = now - (self._first_tick_t if self._first_tick_t is not None else now)
            if not healthy and waited < self.startup_timeout_s:
                return _no_evidence()
            self._source_started = True
            if healthy:
                logger.info("drives healthy after %.3f s; evidence source started", waited)
            else:
                logger.warning(
                    "drives not healthy after %.1f s (%s); evidence source started, robot stays latched",
                    waited,
                    ", ".join(sorted(f.value for f in feedback.faults & DRIVE_FAULTS)),
                )
        return self.source.poll(now)

    @staticmethod
    def _log_events(result: StepResult) -> None:
        for event in result.events:
            data = event.as_dict()
            if event.kind == "transition":
                logger.info(
                    "transition %s -> %s (%s)",
                    data.get("from"),
                    data.get("to"),
                    data.get("cause"),
                    extra={"event": data},
                )
            elif event.kind in _EVENT_LEVELS:
                level = _EVENT_LEVELS[event.kind]
                if event.kind == "reset" and not data.get("accepted", True):
                    level = logging.WARNING
                fields = " ".join(f"{k}={v}" for k, v in data.items() if k not in ("t", "kind"))
                logger.log(level, "%s %s", event.kind, fields, extra={"event": data})
            else:  # command changes: the journal has them; at frame rate while homing
                logger.debug("%s %s", event.kind, data, extra={"event": data})

    # --- the loop -------------------------------------------------------------------------
    def run(self, *, max_ticks: int | None = None, install_signal_handlers: bool = True) -> int:
        """Run until stopped; returns the exit code (0 clean stop, 1 error inside the loop)."""
        restore = self._install_signals() if install_signal_handlers else {}
        try:
            return self._run(max_ticks)
        finally:
            for signum, handler in restore.items():
                signal.signal(signum, handler)

    def _run(self, max_ticks: int | None) -> int:
        clock = self.clock
        deadline = clock.now()
        try:
            while not self._stop.is_set() and (max_ticks is None or self.ticks < max_ticks):
                deadline = self._catch_up(deadline, clock.now())
                self.tick(deadline)
                deadline += self.period_s
                clock.sleep_until(deadline, self._stop)
        except Exception:
            logger.exception("unhandled error in the control loop: quick stop and e-stop frames out")
            self.exit_reason = "internal_error"
            self._final_stop(StopCause.INTERNAL_ERROR)
            return EXIT_FAILURE
        logger.info("control loop stopping (%s): quick stop frames out", self.exit_reason or "max ticks")
        self._final_stop(StopCause.SHUTDOWN)
        return self._stop_exit_code

    def _catch_up(self, deadline: float, now: float) -> float:
        """The time the next tick runs on: its deadline, or the real time after an overrun.

        A tick that overran, or a stall in between (SIGSTOP, the machine swapping), leaves the
        deadline in the past. Ticking on it would judge what was queued meanwhile at a time long
        gone: a heartbeat read in that tick is seconds old by the next one, and a fault first seen
        in it has stood for seconds by the next, so its fault reset would follow at once. The
        missed ticks are skipped and counted instead (never run in a burst), and the next tick
        runs on the real time.
        """
        late = now - deadline
        if late <= self.period_s:
            return deadline
        self.overruns += int(late // self.period_s)
        if now - self._last_overrun_log > 10.0 or late > 1.0:
            self._last_overrun_log = now
            logger.warning(
                "control loop overrun: %.3f s late, %d ticks skipped so far", late, self.overruns
            )
        return now

    def _final_stop(self, cause: StopCause) -> None:
        try:
            self.drives.emergency_stop(cause, self.clock.now())
        except Exception:  # the bus is already broken; nothing more can go out
            logger.exception("final quick stop failed")

    def _install_signals(self) -> dict[signal.Signals, _Handler]:
        if threading.current_thread() is not threading.main_thread():
            return {}

        def _on_signal(signum: int, _frame: FrameType | None) -> None:
            self.request_stop(signal.Signals(signum).name)

        previous: dict[signal.Signals, _Handler] = {}
        for signum in (signal.SIGTERM, signal.SIGINT):
            previous[signum] = signal.getsignal(signum)
            signal.signal(signum, _on_signal)
        return previous

    def close(self) -> None:
        """Close the source and the bus (idempotent enough: each closes once)."""
        try:
            self.source.close()
        finally:
            self.drives.close()

