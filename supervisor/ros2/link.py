"""One Cyclone DDS participant: the four writers and the e-stop reader (the DDS edge).

Not tick-path: :mod:`supervisor.runtime.ros2_bridge` calls the ``publish_*`` methods from its own
thread. Every DDS failure is a :class:`~supervisor.errors.Ros2Error`; the caller logs and counts it.
Remote e-stops arrive on Cyclone DDS's listener thread and go straight to ``on_estop``.

The e-stop topic has two readers. A reliable reader does not match a best-effort writer (DDS's
request-offered rule), and many e-stop and teleop nodes publish with ROS 2's sensor-data profile,
so 20 ``true`` samples from one were once ignored without a trace. The *best-effort* reader
matches every writer; the *reliable* one also matches reliable writers, so their samples are
repeated until they arrive. A sample that comes through both is one e-stop twice, which changes
nothing. A writer that cannot match even the best-effort reader (e.g. exclusive ownership) is
counted by the policy it conflicts on, and logged (rate-limited): see :meth:`DdsLink.counters`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable
from typing import Any

from cyclonedds.core import DDSException, Listener
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from supervisor.config.ros2 import Ros2Config
from supervisor.errors import Ros2Error
from supervisor.log_limit import LogLimiter, suffix
from supervisor.ros2.cyclone_config import cyclone_config_xml
from supervisor.ros2.messages import (
    Bool,
    DiagnosticArray,
    DiagnosticStatus,
    Header,
    KeyValue,
    String,
    Time,
)
from supervisor.ros2.topics import (
    DIAGNOSTICS,
    ESTOP,
    GESTURE_COMMANDS,
    PERSONS,
    STATE,
    Diagnostic,
    Durability,
    TopicQos,
    dds_topic,
)

log = logging.getLogger(__name__)

EstopCallback = Callable[[float], None]  # monotonic arrival time


# DDS QoS policy ids (DDS spec, table "QosPolicy IDs") that can keep a writer and a reader apart
_POLICY_NAMES = {2: "durability", 3: "presentation", 4: "deadline", 5: "latency_budget", 6: "ownership",
                 8: "liveliness", 11: "reliability", 12: "destination_order", 25: "data_representation"}


def _qos(spec: TopicQos, *, best_effort: bool = False) -> Qos:
    durability = (
        Policy.Durability.TransientLocal if spec.durability is Durability.TRANSIENT_LOCAL
        else Policy.Durability.Volatile
    )  # fmt: skip
    # max_blocking_time 0: a write never waits (keep-last history never blocks anyway)
    reliability = Policy.Reliability.BestEffort if best_effort else Policy.Reliability.Reliable(0)
    return Qos(reliability, durability, Policy.History.KeepLast(spec.depth))


class _EstopListener(Listener):
    """Runs on Cyclone's receive thread: counts, hands a true on, logs only through the limiter.

    ``reports_matching``: this reader (the best-effort one) reports matched and incompatible
    writers; the reliable reader's refusal of best-effort writers is expected, not news.
    """

    def __init__(self, on_estop: EstopCallback, counts: Counter[str], lock: threading.Lock,
                 limiter: LogLimiter, *, reports_matching: bool) -> None:
        super().__init__()
        self._on_estop = on_estop
        self.reader: DataReader[Bool] | None = None  # set once the reader exists
        self.counts = counts  # shared by both readers, under lock
        self.publishers = 0  # writers matched now
        self._lock = lock
        self._limiter = limiter
        self._reports_matching = reports_matching

    def _count(self, key: str, n: int = 1) -> None:
        with self._lock:
            self.counts[key] += n

    def _log(self, key: str, message: str, *args: object) -> None:
        with self._lock:
            left_out = self._limiter.admit(key, time.monotonic())
        if left_out is not None:
            log.warning(message + suffix(left_out), *args)

    def on_data_available(self, _reader: object) -> None:
        arrived = time.monotonic()
        reader = self.reader
        if reader is None:  # Cyclone may call back while the reader is being created
            return
        try:
            samples = reader.take(32)
            self._count("estop_samples", len(samples))
            if any(isinstance(s, Bool) and s.data is True for s in samples):
                self._on_estop(arrived)
        except Exception as exc:  # in DDS's thread: never let it escape, never lose the count
            self._count("estop_errors")
            self._log("estop_error", "ros2: reading the estop topic failed: %r", exc)

    def on_requested_incompatible_qos(self, _reader: object, status: Any) -> None:
        if not self._reports_matching:
            return
        policy = _POLICY_NAMES.get(int(status.last_policy_id), f"policy {int(status.last_policy_id)}")
        new = max(1, int(status.total_count_change))
        self._count("estop_incompatible_qos", new)
        self._count(f"estop_incompatible_{policy}", new)
        self._log("estop_incompatible_qos",
                  "ros2: an estop publisher cannot match our reader (incompatible %s QoS); its e-stops "
                  "do not reach this robot", policy)  # fmt: skip

    def on_subscription_matched(self, _reader: object, status: Any) -> None:
        self.publishers = int(status.current_count)


class DdsLink:
    """The participant on ``cfg.domain_id`` and its endpoints (see the module docstring)."""

    def __init__(self, cfg: Ros2Config, on_estop: EstopCallback) -> None:
        """Create the domain, participant, writers and the e-stop reader.

        Raises:
            Ros2Error: Cyclone DDS refused (bad interface, no free participant index, ...).
        """
        self.cfg = cfg
        try:
            self._domain = Domain(cfg.domain_id, cyclone_config_xml(cfg))
            self._participant = DomainParticipant(cfg.domain_id)
            p = self._participant
            ns = cfg.namespace

            def writer(spec_name: str, qos: TopicQos, cls: type[Any]) -> DataWriter[Any]:
                return DataWriter(p, Topic(p, dds_topic(ns, spec_name), cls), _qos(qos))

            self._commands = writer(GESTURE_COMMANDS.name, GESTURE_COMMANDS.qos, String)
            self._state = writer(STATE.name, STATE.qos, String)
            self._persons = writer(PERSONS.name, PERSONS.qos, String)
            self._diagnostics = writer(DIAGNOSTICS.name, DIAGNOSTICS.qos, DiagnosticArray)
            estop_topic = Topic(p, dds_topic(ns, ESTOP.name), Bool)
            self._estop_counts: Counter[str] = Counter()
            lock, limiter = threading.Lock(), LogLimiter()
            self._estop_listeners = []
            self._estop_readers = []
            for best_effort in (True, False):
                listener = _EstopListener(on_estop, self._estop_counts, lock, limiter,
                                          reports_matching=best_effort)  # fmt: skip
                qos = _qos(ESTOP.qos, best_effort=best_effort)
                reader = DataReader(p, estop_topic, qos, listener=listener)
                listener.reader = reader
                self._estop_listeners.append(listener)
                self._estop_readers.append(reader)
            self._lock = lock
        except DDSException as exc:
            raise Ros2Error(f"Cyclone DDS refused the ros2 settings: {exc}") from exc

    def counters(self) -> dict[str, int]:
        """``estop_samples``, ``estop_errors``, ``estop_incompatible_qos`` (and per policy),
        ``estop_publishers`` (matched now)."""
        with self._lock:
            counts = dict(self._estop_counts)
        return {**counts, "estop_publishers": self._estop_listeners[0].publishers}

    def command_subscribers(self) -> int:
        """How many readers of gesture_commands are matched now."""
        try:
            return len(self._commands.get_matched_subscriptions())
        except DDSException:
            return 0

    def publish_command(self, text: str) -> None:
        self._write(self._commands, String(text))

    def publish_state(self, text: str) -> None:
        self._write(self._state, String(text))

    def publish_persons(self, text: str) -> None:
        self._write(self._persons, String(text))

    def publish_diagnostics(self, statuses: Iterable[Diagnostic], wall_time: float) -> None:
        sec = int(wall_time)
        stamp = Time(sec, int((wall_time - sec) * 1e9))
        message = DiagnosticArray(
            Header(stamp, ""),
            [
                DiagnosticStatus(
                    int(d.level), d.name, d.message, d.hardware_id, [KeyValue(k, v) for k, v in d.values]
                )
                for d in statuses
            ],
        )
        self._write(self._diagnostics, message)

    @staticmethod
    def _write(writer: DataWriter[Any], sample: object) -> None:
        try:
            writer.write(sample)
        except DDSException as exc:
            raise Ros2Error(f"DDS write failed: {exc}") from exc

    def close(self) -> None:
        """Delete the participant (its endpoints go with it)."""
        for listener in self._estop_listeners:
            listener.reader = None
        # the Python objects own the DDS entities; dropping them deletes them in order
        del self._estop_readers, self._commands, self._state, self._persons, self._diagnostics
        del self._participant, self._domain
