"""The remote e-stop on real Cyclone DDS: any reliability matches, a QoS that cannot is counted (#5).

The daemon's :class:`DdsLink` and a second participant in this process (a real DDS writer, as a
ROS 2 node would create one) on a domain of this test run, loopback only. DDS matches writers
and readers by QoS inside one process exactly as across the network.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Iterator

import pytest

pytest.importorskip("cyclonedds", reason="the [ros2] extra (cyclonedds) is not installed")

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.topic import Topic

from supervisor.config.ros2 import Ros2Config
from supervisor.ros2.link import DdsLink
from supervisor.ros2.messages import Bool
from supervisor.ros2.topics import ESTOP, dds_topic
from tests.daemon.harness import wait_for

NAMESPACE = "/qos_test"


@pytest.fixture
def link() -> Iterator[tuple[DdsLink, list[float]]]:
    arrivals: list[float] = []
    domain = 100 + os.getpid() % 100  # apart from other test runs on this machine
    cfg = Ros2Config(enabled=True, domain_id=domain, namespace=NAMESPACE, interface="lo", multicast=False,
                     peers=("127.0.0.1",))  # fmt: skip
    edge = DdsLink(cfg, arrivals.append)
    yield edge, arrivals
    edge.close()


def _writer(edge: DdsLink, *policies: object) -> DataWriter[Bool]:
    participant = DomainParticipant(edge.cfg.domain_id)
    topic = Topic(participant, dds_topic(NAMESPACE, ESTOP.name), Bool)
    return DataWriter(participant, topic, Qos(*policies))


@pytest.mark.parametrize("reliability", [Policy.Reliability.BestEffort, Policy.Reliability.Reliable(0)],
                         ids=["best_effort", "reliable"])
def test_an_estop_from_a_best_effort_or_reliable_publisher_arrives(
    link: tuple[DdsLink, list[float]], reliability: object
) -> None:
    edge, arrivals = link
    writer = _writer(edge, reliability, Policy.Durability.Volatile, Policy.History.KeepLast(1))
    wait_for(lambda: edge.counters()["estop_publishers"] == 1, 10, "the publisher matched")
    stop = threading.Event()

    def send() -> None:  # best effort may drop a sample: send until one arrives
        while not stop.wait(0.05):
            writer.write(Bool(True))

    sender = threading.Thread(target=send, daemon=True)
    sender.start()
    try:
        wait_for(lambda: arrivals, 10, "a remote e-stop reached on_estop")
    finally:
        stop.set()
        sender.join()
    assert edge.counters()["estop_samples"] >= 1
    assert edge.counters().get("estop_incompatible_qos", 0) == 0


def test_a_publisher_that_cannot_match_is_counted_by_its_policy(link: tuple[DdsLink, list[float]]) -> None:
    edge, arrivals = link
    _writer(edge, Policy.Ownership.Exclusive, Policy.Reliability.Reliable(0))  # ours is shared
    wait_for(lambda: edge.counters().get("estop_incompatible_qos", 0) >= 1, 10, "the mismatch counted")
    counts = edge.counters()
    assert counts["estop_incompatible_ownership"] >= 1
    assert counts["estop_publishers"] == 0 and not arrivals
