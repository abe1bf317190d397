"""Prometheus metrics of the daemon, served read-only on loopback (prometheus-client).

Own registry (not the library's global one), so tests and several daemons in one process do not
share counters. Everything is updated from the control tick; each update is a few microseconds.
The HTTP server runs in prometheus-client's own thread and offers no control at all.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from typing import Any

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest
from prometheus_client import Enum as EnumMetric
from prometheus_client.exposition import start_http_server

from supervisor.config.daemon import MetricsConfig
from supervisor.vocabulary import State

log = logging.getLogger(__name__)

PREFIX = "gesture_supervisor"
# capture → perception → core → frame on the bus: a few ms to a few hundred ms
LATENCY_BUCKETS = (0.001, 0.002, 0.005, 0.01, 0.02, 0.035, 0.05, 0.075, 0.1, 0.15, 0.2, 0.3, 0.5, 1.0, 2.0)

# stage names of the latency histogram: capture -> perception (camera source) -> the tick's own
# stages (bus_read, source_poll, core, bus_write) -> tick_to_bus (tick start to frames written)
# -> capture_to_bus (capture time of a new frame to the frames it caused)
STAGES = ("capture_to_perception", "perception", "bus_read", "source_poll", "core", "bus_write",
          "tick_to_bus", "capture_to_bus")  # fmt: skip


class DaemonMetrics:
    """All metrics of one daemon, and (optionally) the HTTP endpoint that serves them."""

    def __init__(self) -> None:
        self.registry = CollectorRegistry(auto_describe=True)
        r = self.registry
        self.state = EnumMetric(
            f"{PREFIX}_state", "Current controller state.", states=[s.value for s in State], registry=r
        )
        self.transitions = Counter(
            f"{PREFIX}_transitions", "State transitions by target state and cause.",
            ["to", "cause"], registry=r,
        )
        self.estops = Counter(f"{PREFIX}_estops", "Entries into e-stop by cause.", ["cause"], registry=r)
        self.latency = Histogram(
            f"{PREFIX}_stage_latency_seconds", "Latency per pipeline stage.", ["stage"],
            buckets=LATENCY_BUCKETS, registry=r,
        )
        self.loop_rate = Gauge(f"{PREFIX}_loop_rate_hz", "Control ticks per second.", registry=r)
        self.tick_overruns = Counter(
            f"{PREFIX}_tick_overruns", "Control ticks that took longer than their period.", registry=r
        )
        self.frame_rate = Gauge(f"{PREFIX}_frame_rate_hz", "New evidence frames per second.", registry=r)
        self.frames_dropped = Counter(
            f"{PREFIX}_frames_dropped", "Camera frames dropped before perception.", registry=r
        )
        self.can_errors = Counter(f"{PREFIX}_can_errors", "CAN send/receive errors.", registry=r)
        self.heartbeat_age = Gauge(
            f"{PREFIX}_drive_heartbeat_age_seconds", "Age of the newest heartbeat per drive node.",
            ["node"], registry=r,
        )
        self.speed_scale = Gauge(f"{PREFIX}_speed_scale", "Speed scale from the warning zone.", registry=r)
        self.persons = Gauge(f"{PREFIX}_persons_in_view", "Persons in view.", registry=r)
        self.nearest_person = Gauge(
            f"{PREFIX}_nearest_person_m", "Distance of the nearest person (NaN: nobody).", registry=r
        )
        self.faults = Gauge(f"{PREFIX}_fault_active", "1 while a fault is active.", ["fault"], registry=r)
        self.resets = Counter(
            f"{PREFIX}_reset_requests", "Reset requests by source and result.", ["source", "result"],
            registry=r,
        )
        self.reloads = Counter(f"{PREFIX}_reloads", "Config reloads by result.", ["result"], registry=r)
        self.journal_errors = Counter(
            f"{PREFIX}_journal_errors", "Failed journal open/write/fsync attempts.", registry=r
        )
        self.journal_lost = Counter(f"{PREFIX}_journal_lost_records", "Records not journaled.", registry=r)
        self.journal_healthy = Gauge(
            f"{PREFIX}_journal_healthy", "1 while the journal is writable.", registry=r
        )
        self.up = Gauge(f"{PREFIX}_ready", "1 once start-up finished (READY=1).", registry=r)
        self.state.state(State.ESTOP.value)
        self.journal_healthy.set(1)
        self._server: Any = None
        self._server_thread: Any = None
        self._counter_marks: dict[str, float] = {}

    # -- endpoint -----------------------------------------------------------------------------
    def serve(self, cfg: MetricsConfig) -> tuple[str, int] | None:
        """Start the HTTP endpoint; a failure is logged and returns ``None`` (metrics are optional).

        Returns:
            The bound ``(address, port)``, or ``None`` when disabled or the bind failed.
        """
        if not cfg.enabled:
            return None
        try:
            self._server, self._server_thread = start_http_server(
                cfg.port, addr=cfg.address, registry=self.registry
            )
        except OSError as exc:
            log.error("metrics endpoint %s:%d not started: %s", cfg.address, cfg.port, exc.strerror or exc)
            return None
        address, port = self._server.server_address[:2]
        log.info("metrics on http://%s:%d/metrics", address, port)
        return str(address), int(port)

    def close(self) -> None:
        """Stop the HTTP endpoint."""
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()
            self._server = None
        if self._server_thread is not None:
            self._server_thread.join(2.0)
            self._server_thread = None

    def render(self) -> bytes:
        """The text exposition (what /metrics returns)."""
        return generate_latest(self.registry)

    # -- helpers used by the daemon -----------------------------------------------------------
    def set_total(self, counter: Counter, total: float, key: str) -> None:
        """Advance ``counter`` to a cumulative ``total`` reported by another component."""
        previous = self._counter_marks.get(key, 0.0)
        if total > previous:
            counter.inc(total - previous)
            self._counter_marks[key] = total

    def set_faults(self, active: Iterable[str], known: Iterable[str]) -> None:
        """1 for each active fault, 0 for the other known ones."""
        active_set = set(active)
        for name in known:
            self.faults.labels(fault=name).set(1.0 if name in active_set else 0.0)
