"""The ROS 2 bridge around the real loop: off the tick path, failures counted, remote e-stop latched.

The DDS edge is replaced here by an in-process recording link (a fake, on purpose: these tests are
about the bridge's threading, back-pressure and failure handling, which a real network would only
make slower and noisier). The wire itself is tested against Fast DDS in tests/ros2.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import pytest

from supervisor.config.ros2 import Ros2Config
from supervisor.ros2.topics import Diagnostic
from supervisor.runtime import ros2_bridge
from supervisor.runtime.ros2_bridge import Ros2Bridge
from supervisor.vocabulary import Direction, Gesture, HandEvidence, State

from .harness import Harness, StaticSource, build_harness

DEMO = Path(__file__).resolve().parents[2] / "config" / "scenarios" / "demo.yaml"
POINT_N = HandEvidence(Gesture.POINTING, 0.95, Direction.N)


class RecordingLink:
    def __init__(self, *, fail: bool = False, block: threading.Event | None = None) -> None:
        self.commands: list[str] = []
        self.states: list[str] = []
        self.persons: list[str] = []
        self.diagnostics: list[list[Diagnostic]] = []
        self.fail = fail
        self.block = block
        self.closed = False

    def _maybe_fail(self) -> None:
        if self.block is not None:
            self.block.wait()
        if self.fail:
            raise OSError("network is down")

    def command_subscribers(self) -> int:
        return 1

    def publish_command(self, text: str) -> None:
        self._maybe_fail()
        self.commands.append(text)

    def publish_state(self, text: str) -> None:
        self._maybe_fail()
        self.states.append(text)

    def publish_persons(self, text: str) -> None:
        self._maybe_fail()
        self.persons.append(text)

    def publish_diagnostics(self, statuses: Iterable[Diagnostic], wall_time: float) -> None:
        self._maybe_fail()
        self.diagnostics.append(list(statuses))

    def counters(self) -> dict[str, int]:
        return {}

    def close(self) -> None:
        self.closed = True


def _factory(link: RecordingLink) -> Callable[[Ros2Config, Callable[[float], None]], RecordingLink]:
    return lambda _cfg, _on_estop: link


def _bridge(h: Harness, link: RecordingLink) -> Ros2Bridge:
    bridge = Ros2Bridge(h.cfg, link_factory=_factory(link))
    bridge.attach(h.loop)
    assert bridge.start()
    return bridge


def _to_idle(h: Harness, source: StaticSource) -> None:
    h.run_until(lambda r: not r.inputs.faults, max_ticks=20)
    source.reset_next = True
    h.run_until(lambda r: r.result.state is State.IDLE, max_ticks=5)


def test_the_demo_scenario_publishes_each_executed_command_once_in_order() -> None:
    h = build_harness(scenario=DEMO)
    link = RecordingLink()
    bridge = _bridge(h, link)
    try:
        h.run_until(lambda r: r.sample.finished, max_ticks=2000)
    finally:
        bridge.stop()
        h.close()
    assert link.commands == ["reset", "navigate N", "navigate NW", "estop", "reset", "home", "stop"]
    assert link.closed
    assert '"state":"idle"' in link.states[-1]
    names = [d.name for d in link.diagnostics[0]]
    assert names[:2] == ["gesture_supervisor: drive node 1", "gesture_supervisor: drive node 2"]
    assert {"gesture_supervisor: can bus", "gesture_supervisor: camera", "gesture_supervisor: control loop",
            "gesture_supervisor: journal", "gesture_supervisor: ros2"} <= set(names)  # fmt: skip


def test_a_remote_estop_from_another_thread_latches_in_the_next_tick() -> None:
    source = StaticSource()
    h = build_harness(source)
    bridge = _bridge(h, RecordingLink())
    try:
        _to_idle(h, source)
        source.hand = POINT_N
        h.run_until(lambda r: r.result.state is State.EXECUTING)
        h.run_ticks(3)
        arrival = threading.Thread(target=bridge._on_estop, args=(time.monotonic(),))  # as DDS's thread does
        arrival.start()
        arrival.join()
        (record,) = h.run_ticks(1)
        assert record.inputs.remote_estop
        assert (record.result.state, record.result.command.cause) == (State.ESTOP, "remote_estop")
        assert h.cfg.can.estop_frame_id in {f.arbitration_id for f in h.tx if f.tick == record.index}
        latch = bridge.last_estop_latch
        assert latch is not None and (latch.tick, latch.ticks_in_between) == (record.index, 0)
        assert bridge.stats()["remote_estops"] == 1
        h.run_ticks(20)
        assert h.records[-1].result.causes == ("remote_estop",)  # latched, though no input any more
        source.hand = None
        h.run_ticks(2)
        source.reset_next = True
        h.run_ticks(2)
        assert h.records[-1].result.state is State.IDLE  # the normal reset clears it
    finally:
        bridge.stop()
        h.close()


def test_a_flood_of_remote_estops_is_counted_each_but_logged_a_few_times(
    caplog: pytest.LogCaptureFixture,
) -> None:
    # a host on the domain sent 74 200 samples in 10 s: one WARNING each drowned the daemon's own lines
    h = build_harness(StaticSource())
    bridge = _bridge(h, RecordingLink())
    try:
        with caplog.at_level("WARNING", logger="supervisor.runtime.ros2_bridge"):
            for _ in range(10_000):
                bridge._on_estop(time.monotonic())
        lines = [r.getMessage() for r in caplog.records if "remote e-stop received" in r.getMessage()]
        assert 1 <= len(lines) <= 6
        stats = bridge.stats()
        assert stats["remote_estops"] == 10_000
        assert stats["log_suppressed"] == 10_000 - len(lines)
    finally:
        bridge.stop()
        h.close()


def test_failing_writes_are_counted_and_change_nothing_for_the_robot() -> None:
    def states(link: RecordingLink | None) -> list[State]:
        h = build_harness(scenario=DEMO)
        bridge = _bridge(h, link) if link is not None else None
        try:
            h.run_until(lambda r: r.sample.finished, max_ticks=2000)
        finally:
            if bridge is not None:
                bridge.stop()
                assert bridge.stats()["errors"] > 0
            h.close()
        return [r.result.state for r in h.records]

    assert states(RecordingLink(fail=True)) == states(None)


def test_dds_that_cannot_start_leaves_the_robot_running() -> None:
    def refuse(_cfg: Ros2Config, _on_estop: Callable[[float], None]) -> RecordingLink:
        raise OSError("no such interface")

    source = StaticSource()
    h = build_harness(source)
    bridge = Ros2Bridge(h.cfg, link_factory=refuse)
    bridge.attach(h.loop)
    try:
        assert not bridge.start()
        assert bridge.stats() == {"errors": 1}
        _to_idle(h, source)  # the robot is usable as ever
    finally:
        bridge.stop()
        h.close()


def test_a_stuck_network_never_blocks_a_tick(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(ros2_bridge, "MAX_PENDING", 5)
    release = threading.Event()
    source = StaticSource()
    h = build_harness(source)
    bridge = _bridge(h, RecordingLink(block=release))
    try:
        _to_idle(h, source)
        for _ in range(10):  # each reset refused while idle is an event, so a record queued
            source.reset_next = True
            h.run_ticks(2)
        assert h.records[-1].result.state is State.IDLE
        assert bridge.stats()["dropped"] > 0
    finally:
        release.set()
        bridge.stop()
        h.close()
