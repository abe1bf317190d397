"""Prometheus metrics of the daemon, served read-only on loopback (prometheus-client).

Own registry (not the library's global one), so tests and several daemons in one process do not
share counters. Everything is updated from the control tick; each update is a few microseconds.
The HTTP endpoint offers no control at all. It is a
:class:`~supervisor.daemon.bounded_server.BoundedServer` rather than prometheus-client's
thread-per-connection server: 300 idle connections to that one made 304 threads, and under the
unit's ``TasksMax=`` the daemon then could not start a thread it needed. Here a connection costs
no thread, a request must arrive within :data:`REQUEST_DEADLINE_S`, at most 32 connections may be
sending one (a newer one evicts the oldest), and two workers render the replies.
"""

from __future__ import annotations

import ipaddress
import logging
import socket
from collections.abc import Iterable, Mapping

from prometheus_client import (
    CONTENT_TYPE_LATEST,
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    generate_latest,
)
from prometheus_client import Enum as EnumMetric

from supervisor.config.daemon import MetricsConfig
from supervisor.daemon.bounded_server import BoundedServer, Limits
from supervisor.vocabulary import State

log = logging.getLogger(__name__)

PREFIX = "gesture_supervisor"
#: the phases of :class:`supervisor.actuation.drive_boot.BootPhase` (held by a test)
BOOT_PHASES = ("waiting for boot-up", "configuring", "configured", "refused")
# capture → perception → core → frame on the bus: a few ms to a few hundred ms
LATENCY_BUCKETS = (0.001, 0.002, 0.005, 0.01, 0.02, 0.035, 0.05, 0.075, 0.1, 0.15, 0.2, 0.3, 0.5, 1.0, 2.0)

# stage names of the latency histogram: capture -> perception (camera source) -> the tick's own
# stages (bus_read, source_poll, core, bus_write) -> tick_to_bus (tick start to frames written)
# -> capture_to_bus (capture time of a new frame to the frames it caused)
STAGES = ("capture_to_perception", "perception", "bus_read", "source_poll", "core", "bus_write",
          "tick_to_bus", "capture_to_bus")  # fmt: skip

REQUEST_DEADLINE_S = 5.0  # a scraper sends its few header lines at once
LIMITS = Limits(max_request_bytes=8192, request_deadline_s=REQUEST_DEADLINE_S, send_timeout_s=5.0,
                max_pending=32, workers=2)  # fmt: skip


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
        self.degrade_level = Gauge(
            f"{PREFIX}_perception_degrade_level",
            "Perception work shed because it is behind the camera (0: none; see perception/degrade.py).",
            registry=r,
        )
        self.perception_behind = Gauge(
            f"{PREFIX}_perception_behind", "1 while perception is behind the camera.", registry=r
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
        self.drive_boot = EnumMetric(
            f"{PREFIX}_drive_boot_phase", "Boot phase of each drive (CiA 302 boot slave).", ["side"],
            states=list(BOOT_PHASES), registry=r,
        )  # fmt: skip
        self.drive_configurations = Gauge(
            f"{PREFIX}_drive_configurations", "Times each drive was configured (a reboot adds one).",
            ["side"], registry=r,
        )  # fmt: skip
        self.simulated_drives = Gauge(
            f"{PREFIX}_simulated_drives", "1 when the drives are simulated in the daemon (not a robot).",
            registry=r,
        )
        self.remote_events = Counter(
            f"{PREFIX}_remote_events",
            "What a remote peer or a local client can cause (DDS samples, QoS mismatches, socket "
            "connections and refusals, CAN frames), counted whether it was logged or not.",
            ["source", "kind"], registry=r,
        )  # fmt: skip
        self.state.state(State.ESTOP.value)
        self.journal_healthy.set(1)
        self._server: BoundedServer | None = None
        self._counter_marks: dict[str, float] = {}

    # -- endpoint -----------------------------------------------------------------------------
    def serve(self, cfg: MetricsConfig) -> tuple[str, int] | None:
        """Start the HTTP endpoint; a failure is logged and returns ``None`` (metrics are optional).

        Returns:
            The bound ``(address, port)``, or ``None`` when disabled or the bind failed.
        """
        if not cfg.enabled:
            return None
        family = socket.AF_INET6 if ipaddress.ip_address(cfg.address).version == 6 else socket.AF_INET
        try:
            listener = socket.create_server((cfg.address, cfg.port), family=family, backlog=128)
        except OSError as exc:
            log.error("metrics endpoint %s:%d not started: %s", cfg.address, cfg.port, exc.strerror or exc)
            return None
        address, port = listener.getsockname()[:2]
        self._server = BoundedServer(
            listener, name="metrics-http", terminator=b"\r\n\r\n", limits=LIMITS,
            answer=self._answer_http, reject=_http_reject,
        )  # fmt: skip
        self._server.start()
        log.info("metrics on http://%s:%d/metrics", address, port)
        return str(address), int(port)

    @property
    def server(self) -> BoundedServer | None:
        """The running endpoint (its counters and liveness), if any."""
        return self._server

    def close(self) -> None:
        """Stop the HTTP endpoint."""
        if self._server is not None:
            self._server.close()
            self._server = None

    def _answer_http(self, request: bytes, _conn: socket.socket) -> bytes:
        method, _, rest = request.partition(b" ")
        target = rest.split(b" ", 1)[0].split(b"?", 1)[0]
        if method not in (b"GET", b"HEAD"):
            return _http(405, "text/plain", b"only GET\n")
        if target not in (b"/", b"/metrics"):
            return _http(404, "text/plain", b"see /metrics\n")
        body = self.render()
        return _http(200, CONTENT_TYPE_LATEST, b"" if method == b"HEAD" else body, len(body))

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

    def set_remote(self, source: str, totals: Mapping[str, int]) -> None:
        """Advance ``remote_events{source, kind}`` to the cumulative ``totals`` of one source."""
        for kind, total in totals.items():
            counter = self.remote_events.labels(source=source, kind=kind)
            self.set_total(counter, total, f"remote:{source}:{kind}")

    def set_drive_boot(self, side: str, phase: str, configurations: int) -> None:
        if phase in BOOT_PHASES:
            self.drive_boot.labels(side=side).state(phase)
        self.drive_configurations.labels(side=side).set(configurations)

    def set_faults(self, active: Iterable[str], known: Iterable[str]) -> None:
        """1 for each active fault, 0 for the other known ones."""
        active_set = set(active)
        for name in known:
            self.faults.labels(fault=name).set(1.0 if name in active_set else 0.0)


_REASONS = {200: "OK", 400: "Bad Request", 404: "Not Found", 405: "Method Not Allowed",
            408: "Request Timeout", 413: "Content Too Large", 500: "Internal Server Error",
            503: "Service Unavailable"}  # fmt: skip
_REJECT_STATUS = {"timeout": 408, "too_large": 413, "busy": 503, "internal": 500}


def _http(status: int, content_type: str, body: bytes, length: int | None = None) -> bytes:
    head = (f"HTTP/1.0 {status} {_REASONS[status]}\r\nContent-Type: {content_type}\r\n"
            f"Content-Length: {len(body) if length is None else length}\r\nConnection: close\r\n\r\n")
    return head.encode("ascii") + body


def _http_reject(why: str) -> bytes:
    status = _REJECT_STATUS.get(why, 400)
    return _http(status, "text/plain", f"{_REASONS[status]}\n".encode())
