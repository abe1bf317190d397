"""One Cyclone DDS participant: the four writers and the e-stop reader (the DDS edge).

Not tick-path: :mod:`supervisor.runtime.ros2_bridge` calls the ``publish_*`` methods from its own
thread. Every DDS failure is a :class:`~supervisor.errors.Ros2Error`; the caller logs and counts it.
Remote e-stops arrive on Cyclone DDS's listener thread and go straight to ``on_estop``.
"""

from __future__ import annotations

import logging
import time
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


def _qos(spec: TopicQos) -> Qos:
    durability = (
        Policy.Durability.TransientLocal if spec.durability is Durability.TRANSIENT_LOCAL
        else Policy.Durability.Volatile
    )  # fmt: skip
    # max_blocking_time 0: a write never waits (keep-last history never blocks anyway)
    return Qos(Policy.Reliability.Reliable(0), durability, Policy.History.KeepLast(spec.depth))


class _EstopListener(Listener):
    def __init__(self, on_estop: EstopCallback) -> None:
        super().__init__()  # type: ignore[no-untyped-call]
        self._on_estop = on_estop
        self.reader: DataReader[Bool] | None = None  # set once the reader exists
        self.errors = 0

    def on_data_available(self, _reader: object) -> None:
        arrived = time.monotonic()
        reader = self.reader
        if reader is None:  # Cyclone may call back while the reader is being created
            return
        try:
            samples = reader.take(32)
            if any(isinstance(s, Bool) and s.data for s in samples):
                self._on_estop(arrived)
        except Exception:  # in DDS's thread: never let it escape, never lose the count
            self.errors += 1
            log.exception("ros2: reading the estop topic failed")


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
            self._estop_listener = _EstopListener(on_estop)
            estop_topic = Topic(p, dds_topic(ns, ESTOP.name), Bool)
            reader = DataReader(p, estop_topic, _qos(ESTOP.qos), listener=self._estop_listener)
            self._estop_listener.reader = reader
            self._estop_reader = reader
        except DDSException as exc:
            raise Ros2Error(f"Cyclone DDS refused the ros2 settings: {exc}") from exc

    @property
    def estop_errors(self) -> int:
        return self._estop_listener.errors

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
        self._estop_listener.reader = None
        # the Python objects own the DDS entities; dropping them deletes them in order
        del self._estop_reader, self._commands, self._state, self._persons, self._diagnostics
        del self._participant, self._domain
