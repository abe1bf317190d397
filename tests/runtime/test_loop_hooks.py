"""The loop's hooks for the daemon services: observers, injected reset, config swap at a safe point."""

from __future__ import annotations

import threading

from supervisor.runtime.control_loop import TickRecord
from supervisor.vocabulary import Direction, Fault, Gesture, HandEvidence, State

from .harness import StaticSource, build_harness

POINT_N = HandEvidence(Gesture.POINTING, 0.95, Direction.N)


def test_startup_holds_the_evidence_source_until_the_drives_are_healthy() -> None:
    source = StaticSource()
    h = build_harness(source)
    try:
        h.step_sims = False  # drives not up yet
        h.run_ticks(10)
        assert all(r.sample.evidence_t is None for r in h.records)
        source.reset_next = True  # a reset now would be lost: the source is not even polled
        h.step_sims = True
        h.run_until(lambda r: r.sample.evidence_t is not None, max_ticks=5)
        assert h.records[-1].result.state is State.IDLE  # the pending reset arrived once healthy
    finally:
        h.close()


def test_injected_reset_from_another_thread_resets_once() -> None:
    h = build_harness(StaticSource())
    try:
        h.run_until(lambda r: not r.inputs.faults, max_ticks=20)
        h.run_ticks(2)
        assert h.records[-1].result.state is State.ESTOP
        thread = threading.Thread(target=h.loop.request_reset)
        thread.start()
        thread.join()
        h.run_ticks(3)
        assert [r.inputs.reset_requested for r in h.records[-3:]] == [True, False, False]
        assert h.records[-1].result.state is State.IDLE
    finally:
        h.close()


def test_config_swap_waits_for_a_safe_point_and_keeps_state_and_start_pose() -> None:
    source = StaticSource()
    h = build_harness(source)
    try:
        h.run_until(lambda r: not r.inputs.faults, max_ticks=20)
        source.reset_next = True
        h.run_ticks(1)
        source.hand = POINT_N
        h.run_until(lambda r: r.result.state is State.EXECUTING)
        applied: list[int] = []
        old_core = h.loop.core
        start_pose = old_core.start_pose
        assert start_pose is not None  # the drives report odometry
        new_cfg = h.cfg.model_copy(update={"control": h.cfg.control.model_copy(update={"rate_hz": 25.0})})
        h.loop.request_config(new_cfg, on_applied=lambda: applied.append(h.loop.ticks))
        h.run_ticks(20)
        assert not applied and h.loop.config is not new_cfg  # never while executing
        source.hand = None
        h.run_until(lambda r: r.result.state is State.IDLE)
        h.run_ticks(1)
        assert applied and h.loop.config is new_cfg and h.loop.period_s == 1 / 25.0
        assert h.loop.core.config is new_cfg
        assert h.records[-1].result.state is State.IDLE  # a reload neither latches nor moves
        assert h.loop.core.start_pose == start_pose  # home still goes back there
    finally:
        h.close()


def test_an_observer_that_raises_stops_the_loop_with_exit_1_instead_of_being_dropped() -> None:
    # issue 9/10: a dropped observer silently took status, journal and watchdog with it
    h = build_harness(StaticSource())
    calls: list[int] = []

    class Broken:
        def on_tick(self, record: TickRecord) -> None:
            calls.append(record.index)
            raise RuntimeError("observer bug")

    try:
        broken = Broken()
        h.loop.observers.insert(0, broken)
        h.run_ticks(1)
        assert calls == [0] and broken not in h.loop.observers
        assert len(h.records) == 1  # the other observers still saw that tick
        assert h.loop.stopping and h.loop.exit_reason == "observer_failed"
    finally:
        h.close()


def test_request_stop_ends_run_with_exit_0() -> None:
    h = build_harness(StaticSource())

    class StopAfter:
        def on_tick(self, record: TickRecord) -> None:
            if record.index == 9:
                h.loop.request_stop("test")

    try:
        h.loop.observers.append(StopAfter())
        assert h.loop.run(install_signal_handlers=False) == 0
        assert h.loop.ticks == 10 and h.loop.exit_reason == "test"
    finally:
        h.close()


def test_restart_with_faulted_drives_recovers_them_while_latched_then_accepts_the_reset() -> None:
    # as after a SIGKILL: the drives' watchdogs faulted them before this daemon started
    source = StaticSource()
    source.reset_next = True
    h = build_harness(source, sim_options={"fail_after": 0.0})
    try:
        h.run_ticks(1)
        assert all(s.state.value == "fault" for s in h.sims)
        rec = h.run_until(lambda r: r.sample.evidence_t is not None, max_ticks=100)
        assert all(s.state.value == "switch_on_disabled" for s in h.sims)  # fault reset while latched
        assert any(Fault.DRIVE_FAULT in r.inputs.faults for r in h.records)
        assert all(r.result.state is State.ESTOP for r in h.records[:-1])  # held latched meanwhile
        assert rec.result.state is State.IDLE  # the operator's reset, once the drives were healthy
    finally:
        h.close()
