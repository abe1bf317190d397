"""Per-tick metrics of the daemon: what one finished tick tells Prometheus (tick-path, O(1)).

:class:`TickMetrics` is fed by :class:`~supervisor.daemon.services.DaemonServices` with
every :class:`~supervisor.runtime.control_loop.TickRecord`; it also keeps the loop and frame
rates the status snapshot shows.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

from supervisor.daemon.journal import EventJournal
from supervisor.daemon.metrics import DaemonMetrics
from supervisor.vocabulary import Fault

if TYPE_CHECKING:
    from supervisor.runtime.control_loop import ControlLoop, TickRecord

_RATE_WINDOW_S = 1.0


class RateMeter:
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


class TickMetrics:
    """State, speed, persons, faults, rates, latencies, bus and journal counters per tick."""

    def __init__(self, metrics: DaemonMetrics) -> None:
        self.metrics = metrics
        self.loop_rate = RateMeter()
        self.frame_rate = RateMeter()
        self._last_evidence_t: float | None = None

    def observe(self, record: TickRecord, loop: ControlLoop | None, journal: EventJournal | None) -> None:
        m = self.metrics
        result = record.result
        inputs = record.inputs
        m.state.state(result.state.value)
        m.speed_scale.set(result.speed_scale)
        m.persons.set(len(inputs.persons))
        m.nearest_person.set(min((p.distance_m for p in inputs.persons), default=math.nan))
        m.set_faults((f.value for f in inputs.faults), (f.value for f in Fault))
        self.loop_rate.tick(record.now)
        m.loop_rate.set(self.loop_rate.rate)
        wall_now = time.monotonic()
        m.latency.labels(stage="tick_to_bus").observe(max(0.0, wall_now - record.now))
        for stage, seconds in record.stage_s:
            m.latency.labels(stage=stage).observe(seconds)
        evidence_t = inputs.evidence_t
        new_frame = evidence_t is not None and evidence_t != self._last_evidence_t
        self._last_evidence_t = evidence_t
        self.frame_rate.tick(record.now, new_frame)
        m.frame_rate.set(self.frame_rate.rate)
        if new_frame and evidence_t is not None:
            m.latency.labels(stage="capture_to_bus").observe(max(0.0, wall_now - evidence_t))
            self._observe_camera(loop, new_frame)
        if loop is not None:
            m.set_total(m.tick_overruns, loop.overruns, "overruns")
            counters = loop.drives.counters
            m.set_total(m.can_errors, counters.get("tx_errors", 0) + counters.get("rx_errors", 0), "can")
        for drive in record.feedback.drives:
            age = drive.heartbeat_age_s
            m.heartbeat_age.labels(node=str(drive.node_id)).set(math.inf if age is None else age)
        if journal is not None:
            health = journal.health()
            m.set_total(m.journal_errors, health.errors, "journal_errors")
            m.set_total(m.journal_lost, health.lost, "journal_lost")
            m.journal_healthy.set(1 if health.healthy else 0)

    def _observe_camera(self, loop: ControlLoop | None, new_frame: bool) -> None:
        # the camera source knows its own stages (decode, hand, pose, ...) and drops
        stats_fn = getattr(loop.source, "stats", None) if loop is not None else None
        if not callable(stats_fn):
            return
        stats = stats_fn()
        m = self.metrics
        m.set_total(m.frames_dropped, getattr(stats, "dropped", 0), "frames_dropped")
        degrade = getattr(stats, "degrade", None)
        if degrade is not None:
            m.degrade_level.set(degrade.level)
            m.perception_behind.set(1 if degrade.behind else 0)
        latency = getattr(stats, "last_latency_s", None)
        if latency is not None:
            m.latency.labels(stage="capture_to_perception").observe(latency)
        if new_frame:  # the wall time: the stages overlap (pose runs on its own thread)
            perception = getattr(stats, "last_perception_s", None)
            if perception is not None:
                m.latency.labels(stage="perception").observe(perception)
