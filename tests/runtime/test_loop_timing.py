"""The loop's time after a stall: the first tick runs on the real time, and the stall is counted.

A stall is the daemon not running for a while (SIGSTOP, a swapped-out page, a hung camera call in
the loop thread). The clock here is fake so the test counts ticks, not seconds: it jumps over the
stall while the two simulated drives keep running through it on their own clock, as separate
processes would (their watchdogs fault them: the supervisor went quiet). Real python-can bus,
core, CANopen edge and drive simulators otherwise.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from supervisor.actuation.cia402 import Controlword
from supervisor.runtime.control_loop import FakeClock, TickRecord
from supervisor.vocabulary import Fault

from .harness import StaticSource, build_harness

STALL_S = 3.0


class StallingClock(FakeClock):
    """A fake clock whose next sleep, once armed, oversleeps its deadline by ``stall_s``."""

    def __init__(self, start: float, during_stall: Callable[[float], None]) -> None:
        super().__init__(start)
        self.stall_s = 0.0
        self._during_stall = during_stall

    def sleep_until(self, deadline: float, stop: threading.Event) -> None:
        super().sleep_until(deadline, stop)
        end, self.stall_s = self.t + self.stall_s, 0.0
        while self.t < end:  # the world goes on while the loop is stopped
            self.t = min(end, self.t + 0.01)
            self._during_stall(self.t)


def test_the_first_tick_after_a_stall_runs_on_the_real_time_and_counts_the_overrun() -> None:
    h = build_harness(StaticSource(), boot=True)  # the boot sets the drives' consumer heartbeat
    h.step_sims = False  # the drives run on the real time (the clock), not on the loop's tick time

    def step_drives(t: float) -> None:
        for sim in h.sims:
            sim.step(t)

    clock = StallingClock(h.clock.t, step_drives)
    h.loop.clock = clock
    real_t: list[float] = []  # the clock's time at each tick, beside the tick's own ``now``
    stall_after: list[int] = []

    class World:
        def on_tick(self, record: TickRecord) -> None:
            real_t.append(clock.t)
            step_drives(clock.t)
            if not stall_after and record.index >= 20 and not record.inputs.faults:
                stall_after.append(record.index)  # booted, drives healthy and latched: now stall
                clock.stall_s = STALL_S

    h.loop.observers.append(World())
    period, retry_s = h.loop.period_s, h.cfg.can.fault_reset_retry_s
    try:
        h.loop.run(max_ticks=300, install_signal_handlers=False)
        assert stall_after, "the drives never became healthy"
        first = stall_after[0] + 1
        after = h.records[first:]
        assert [r.now for r in after] == real_t[first:]  # every tick on the real time, the first too
        assert h.loop.overruns >= int(STALL_S / period) - 1  # the ticks the stall swallowed, counted
        # the drives' queued heartbeats are judged at the real time: not "3 s old"
        assert not any(Fault.DRIVE_HEARTBEAT_LOST in r.inputs.faults for r in after)
        # their consumer heartbeat tripped during the stall (EMCY 0x8130); the fault is reported for
        # fault_reset_retry_s before the first fault reset acknowledges it
        seen = next(r for r in after if Fault.DRIVE_FAULT in r.inputs.faults)
        assert seen.index == first
        node = h.cfg.can.left_node_id
        reset_tick = next(t for t, p in h.rpdos(node, own=True) if p.controlword == Controlword.FAULT_RESET)
        assert real_t[reset_tick] - real_t[seen.index] >= retry_s - 1e-9
    finally:
        h.close()
