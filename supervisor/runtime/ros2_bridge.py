"""The loop's ROS 2 side: publishes off the tick path, feeds remote e-stops in (``ros2.enabled``).

:class:`Ros2Bridge` is a loop observer. On the tick path it only keeps a reference to the tick's
record (immutable values) and, when the tick had events, queues it and wakes its own thread; that
thread builds the messages (:mod:`supervisor.runtime.ros2_payloads`) and writes them through the
DDS edge (:mod:`supervisor.ros2.link`). A tick never waits for DDS.

* ``gesture_commands`` and ``state``: for every tick with events (state is transient local, so a
  late subscriber gets the newest);
* ``persons``: on new evidence, at most :data:`PERSONS_MIN_GAP_S` apart;
* ``diagnostics``: every :data:`DIAGNOSTICS_PERIOD_S`.

A DDS failure (cannot open, a write fails, the queue overflows) is logged (rate-limited) and
counted (:meth:`Ros2Bridge.stats`, the ``ros2`` diagnostic row); it never stops or starts the
robot. DDS carries no safety function here: the robot stops on its own inputs (open palm,
people, faults, the CAN e-stop and the drives' watchdogs) whether DDS works or not, so losing
DDS is no reason to stop, and a network hiccup on a fleet network must not halt every robot.

One input comes back: ``<namespace>/estop`` (``std_msgs/Bool``). ``true`` makes the next tick's
``TickInputs.remote_estop`` true (:meth:`ControlLoop.request_remote_estop`), and the core's
``remote_estop`` rule latches it like any e-stop: it clears only by a normal reset. Nothing else is
taken from the network: DDS (without DDS Security) lets any host on the domain publish, so the
only command that is safe to accept from anyone is one whose worst misuse is a needless stop.
Motion or a reset from the network would let a host that cannot see the robot move it or clear a
latch that someone at the robot set.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import logging
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Protocol, TypeVar

from supervisor.config.ros2 import Ros2Config
from supervisor.config.schema import SupervisorConfig
from supervisor.core.zones import separation_distances
from supervisor.errors import Ros2Error
from supervisor.log_limit import LogLimiter, suffix
from supervisor.ros2.topics import (
    DIAGNOSTICS,
    GESTURE_COMMANDS,
    PERSONS,
    PUBLISHED,
    STATE,
    Diagnostic,
    dds_topic,
)
from supervisor.runtime.native_stderr import NativeStderr
from supervisor.runtime.ros2_payloads import (
    CommandAnnouncer,
    DaemonFacts,
    diagnostics,
    persons_json,
    state_json,
)

if TYPE_CHECKING:
    from supervisor.runtime.control_loop import ControlLoop, TickRecord

log = logging.getLogger(__name__)

WORKER_PERIOD_S = 0.05  # the publisher thread's pace when no tick wakes it (persons, diagnostics)
PERSONS_MIN_GAP_S = 0.1
DIAGNOSTICS_PERIOD_S = 1.0
MAX_PENDING = 1000  # records with events waiting for the publisher; beyond that, dropped and counted
ERROR_LOG_GAP_S = 30.0
_P = TypeVar("_P")


class Ros2Link(Protocol):
    """The DDS edge as the bridge uses it (``supervisor.ros2.link.DdsLink``)."""

    def command_subscribers(self) -> int: ...

    def publish_command(self, text: str) -> None: ...

    def publish_state(self, text: str) -> None: ...

    def publish_persons(self, text: str) -> None: ...

    def publish_diagnostics(self, statuses: Iterable[Diagnostic], wall_time: float) -> None: ...

    def counters(self) -> dict[str, int]: ...

    def close(self) -> None: ...


LinkFactory = Callable[[Ros2Config, Callable[[float], None]], Ros2Link]


def dds_available() -> bool:
    """True when the ``[ros2]`` extra (cyclonedds) is installed; imports nothing."""
    return importlib.util.find_spec("cyclonedds") is not None


def _cyclone_link(cfg: Ros2Config, on_estop: Callable[[float], None]) -> Ros2Link:
    if not dds_available():
        raise Ros2Error("ros2.enabled needs the [ros2] extra: pip install -c constraints.txt -e '.[ros2]'")
    from supervisor.ros2.link import DdsLink  # noqa: PLC0415 - DDS only when enabled

    return DdsLink(cfg, on_estop)


@dataclasses.dataclass(frozen=True, slots=True)
class EstopLatch:
    """How fast a remote e-stop reached the core."""

    tick: int  # index of the tick whose inputs carried it
    # ticks that finished between arrival and that tick: 0 when it arrived between two ticks, 1
    # when it arrived inside a tick that had already read its inputs; more would be a missed tick
    ticks_in_between: int
    delay_s: float  # arrival to the end of that tick


class Ros2Bridge:
    """Loop observer publishing on ROS 2 topics (see the module docstring)."""

    def __init__(
        self,
        config: SupervisorConfig,
        *,
        journal_health: Callable[[], dict[str, object]] | None = None,
        link_factory: LinkFactory = _cyclone_link,
        channel: str | None = None,
        echo: Callable[[str, str], None] | None = None,
    ) -> None:
        """
        Args:
            config: the config in force (``ros2``, and the zones and CAN channel for the messages).
            journal_health: the daemon journal's health, for the diagnostics (None: no journal here).
            link_factory: opens the DDS edge (tests give a failing or recording one).
            channel: the CAN channel named in the diagnostics (default ``can.channel``).
            echo: called with (topic, text) after each gesture_commands message (the demo prints them).
        """
        self.cfg = config.ros2
        self._zones = separation_distances(config.proximity, config.can.limits)
        self._channel = channel or config.can.channel
        self._journal_health = journal_health
        self._link_factory = link_factory
        self._echo = echo
        self._link: Ros2Link | None = None
        self._loop: ControlLoop | None = None
        self._pending: deque[TickRecord] = deque()
        self._latest: TickRecord | None = None
        self._initial = True
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._announcer = CommandAnnouncer()
        self._counts: Counter[str] = Counter()  # published per topic, errors, dropped, remote_estops
        self._counts_lock = threading.Lock()
        self._estop_arrivals: deque[tuple[float, int]] = deque(maxlen=64)  # (monotonic, loop.ticks)
        self.last_estop_latch: EstopLatch | None = None
        self._last_error_log = float("-inf")
        self._estop_log = LogLimiter()  # a host on the domain decides how often a sample comes
        self._native: NativeStderr | None = None  # Cyclone's fd 2 through the limiter, while DDS runs
        self._persons_evidence_t: float | None = None
        self._persons_at = float("-inf")
        self._diagnostics_at = float("-inf")
        self._rate_mark: tuple[float, int] | None = None  # (monotonic, tick index) at the last diagnostics
        self._loop_hz = 0.0

    # --- set-up path -----------------------------------------------------------------------
    def attach(self, loop: ControlLoop) -> None:
        """Observe ``loop`` and send it remote e-stops (call before :meth:`start`)."""
        self._loop = loop
        if self not in loop.observers:
            loop.observers.append(self)

    def start(self) -> bool:
        """Open DDS and start the publisher thread; False (logged, counted) when DDS cannot open."""
        cfg = self.cfg
        if self._link_factory is _cyclone_link:  # Cyclone's own warnings through the limiter
            native = NativeStderr()
            self._native = native if native.start() else None
        try:
            self._link = self._link_factory(cfg, self._on_estop)
        except Exception as exc:  # missing extra, refused settings: the robot runs on without DDS
            self._count("errors")
            log.error("ros2: DDS not started, the robot runs without it: %s", exc)
            self._stop_native()
            return False
        self._thread = threading.Thread(target=self._work, name="ros2-publisher", daemon=True)
        self._thread.start()
        log.info(
            "ros2: publishing on domain %d namespace %s (%s), interface %s, multicast %s%s",
            cfg.domain_id, cfg.namespace,
            ", ".join(dds_topic(cfg.namespace, t.name) for t in PUBLISHED),
            cfg.interface or "default", "on" if cfg.multicast else "off",
            f", peers {', '.join(cfg.peers)}" if cfg.peers else "",
        )  # fmt: skip
        return True

    def wait_for_subscriber(self, timeout_s: float) -> bool:
        """Wait until someone subscribes to gesture_commands (set-up path; the demo uses it)."""
        deadline = time.monotonic() + timeout_s
        while self._link is not None:
            if self._link.command_subscribers() > 0:
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.05)
        return False

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def stop(self, timeout_s: float = 2.0) -> None:
        """Publish what is queued, stop the thread, close DDS (idempotent)."""
        thread, self._thread = self._thread, None
        if thread is not None:
            self._stopping.set()
            self._wake.set()
            thread.join(timeout_s)
        stats = self.stats()  # with the DDS edge's counts, before it closes
        link, self._link = self._link, None
        if link is not None:
            try:
                link.close()
            except Exception:
                log.exception("ros2: closing DDS failed")
        self._stop_native()
        if stats:
            log.info("ros2: %s", ", ".join(f"{k} {v}" for k, v in sorted(stats.items())))

    def _stop_native(self) -> None:
        native, self._native = self._native, None
        if native is not None:
            native.stop()

    def stats(self) -> dict[str, int]:
        """Counters: ``published_<topic>``, ``errors``, ``dropped``, ``remote_estops``,
        ``log_suppressed``, and the DDS edge's own (``estop_samples``, ``estop_incompatible_qos``,
        ``estop_publishers``, ...; :meth:`DdsLink.counters`), ``native_lines`` and
        ``native_not_logged`` (Cyclone's own stderr, :mod:`~supervisor.runtime.native_stderr`).
        Thread-safe."""
        with self._counts_lock:
            counts = dict(self._counts)
        native = self._native
        if native is not None:
            counts.update(native.counts())
        link = self._link
        if link is not None:
            try:
                counts.update(link.counters())
            except Exception:  # counters are a report: never let them fail the caller
                counts["errors"] = counts.get("errors", 0) + 1
        return counts

    # --- tick path -------------------------------------------------------------------------
    def on_tick(self, record: TickRecord) -> None:
        """Keep the record; queue it and wake the publisher when it has events. Tick-path."""
        self._latest = record
        if record.inputs.remote_estop and self._estop_arrivals:
            self._note_estop_latch(record)
        if record.result.events or self._initial:
            self._initial = False
            if len(self._pending) >= MAX_PENDING:  # the publisher is stuck: never wait for it
                self._count("dropped")
            else:
                self._pending.append(record)
            self._wake.set()

    def _note_estop_latch(self, record: TickRecord) -> None:
        arrived, ticks_then = self._estop_arrivals[0]
        self._estop_arrivals.clear()
        latch = EstopLatch(record.index, record.index - ticks_then, time.monotonic() - arrived)
        self.last_estop_latch = latch
        with self._counts_lock:
            left_out = self._estop_log.admit("remote_estop_latched", time.monotonic())
        if left_out is not None:
            log.warning(
                "ros2: remote e-stop latched by tick %d (%d tick(s) in between, %.1f ms after it arrived)%s",
                latch.tick, latch.ticks_in_between, latch.delay_s * 1000, suffix(left_out),
            )  # fmt: skip

    # --- DDS listener thread ---------------------------------------------------------------
    def _on_estop(self, arrived: float) -> None:
        self._count("remote_estops")
        loop = self._loop
        if loop is None:
            return  # nothing to stop yet: the core boots latched anyway
        self._estop_arrivals.append((arrived, loop.ticks))
        loop.request_remote_estop()
        with self._counts_lock:  # DDS's thread; the count above is kept whether logged or not
            left_out = self._estop_log.admit("remote_estop", time.monotonic())
            if left_out is None:
                self._counts["log_suppressed"] += 1
        if left_out is not None:
            log.warning("ros2: remote e-stop received on %s%s", dds_topic(self.cfg.namespace, "estop"),
                        suffix(left_out))

    # --- publisher thread ------------------------------------------------------------------
    def _work(self) -> None:
        while True:
            self._wake.wait(WORKER_PERIOD_S)
            self._wake.clear()
            stopping = self._stopping.is_set()
            try:
                self._publish_pending()
                self._publish_periodic()
            except Exception:  # a bug here must not end publishing silently, nor touch the robot
                self._count("errors")
                log.exception("ros2: publisher error")
            if stopping:
                return

    def _publish_pending(self) -> None:
        link = self._link
        while self._pending and link is not None:
            record = self._pending.popleft()
            for text in self._announcer.update(record.result.events):
                sent = self._publish(GESTURE_COMMANDS.name, link.publish_command, text)
                if sent and self._echo is not None:
                    self._echo(GESTURE_COMMANDS.name, text)
            self._publish(STATE.name, link.publish_state,
                          state_json(record.result, record.inputs, record.now, time.time()))  # fmt: skip

    def _publish_periodic(self) -> None:
        record, link = self._latest, self._link
        if record is None or link is None:
            return
        mono = time.monotonic()
        evidence_t = record.inputs.evidence_t
        if evidence_t != self._persons_evidence_t and mono - self._persons_at >= PERSONS_MIN_GAP_S:
            self._persons_evidence_t, self._persons_at = evidence_t, mono
            self._publish(PERSONS.name, link.publish_persons,
                          persons_json(record.inputs, self._zones, record.now, time.time()))  # fmt: skip
        if mono - self._diagnostics_at >= DIAGNOSTICS_PERIOD_S:
            self._diagnostics_at = mono
            facts = self._facts(record, mono)
            rows = diagnostics(record.feedback, record.inputs, record.now, facts, self._channel)
            wall = time.time()
            self._publish(DIAGNOSTICS.name, lambda r: link.publish_diagnostics(r, wall), rows)

    def _facts(self, record: TickRecord, mono: float) -> DaemonFacts:
        if self._rate_mark is not None and mono > self._rate_mark[0]:
            self._loop_hz = (record.index - self._rate_mark[1]) / (mono - self._rate_mark[0])
        self._rate_mark = (mono, record.index)
        loop = self._loop
        journal = None
        if self._journal_health is not None:
            journal = self._journal_health()
        return DaemonFacts(
            loop_hz=self._loop_hz,
            overruns=loop.overruns if loop is not None else 0,
            bus_counters=dict(loop.drives.counters) if loop is not None else {},
            journal=journal,
            dds=self.stats(),
            perception=_degrade_of(loop.source if loop is not None else None),
        )

    def _publish(self, topic: str, write: Callable[[_P], None], payload: _P) -> bool:
        try:
            write(payload)
        except Exception as exc:
            self._count("errors")
            now = time.monotonic()
            if now - self._last_error_log >= ERROR_LOG_GAP_S:
                self._last_error_log = now
                log.error("ros2: publishing %s failed (%d errors so far): %s",
                          topic, self.stats().get("errors", 0), exc)  # fmt: skip
            return False
        self._count(f"published_{topic}")
        return True

    def _count(self, key: str) -> None:
        with self._counts_lock:
            self._counts[key] += 1


def _degrade_of(source: object) -> dict[str, object] | None:
    """The camera source's degrade report (a source without one, a scenario: ``None``)."""
    stats = getattr(source, "stats", None)
    degrade = getattr(stats(), "degrade", None) if callable(stats) else None
    return None if degrade is None else degrade.as_dict()
