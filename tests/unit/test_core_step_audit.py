"""``step()`` does no I/O and logs nothing, seen from the interpreter rather than from the imports.

The import contracts (``pyproject.toml``, ``test_purity.py``) say what the core may *import*; this
test watches what one core *does* over a scenario through every state: CPython's audit hooks
(PEP 578) report every ``open``, socket, subprocess, ``os.*`` file operation, ``exec``, ``import``
of a module not yet loaded, ``ctypes`` call, ``time.sleep``..., and a handler on the root logger
(every logger enabled, ``transitions`` included, as in a fresh process) receives every record.
Both count only what happens inside ``SupervisorCore.step`` on this thread.

An audit hook cannot be removed once added (``sys.addaudithook``), so the module adds one hook
that records only while :data:`_WATCH` names the watching thread.
"""

from __future__ import annotations

import logging
import math
import sys
import threading
from collections.abc import Iterator
from typing import Any

import pytest
from core_support import DT, Driver, hand, pointing

from supervisor.vocabulary import Fault, Gesture, Pose2D, State, StepResult, TickInputs

_WATCH: list[int] = []  # the thread id being watched; empty: nothing is recorded
_EVENTS: list[tuple[str, str]] = []


def _hook(event: str, args: tuple[Any, ...]) -> None:
    if _WATCH and threading.get_ident() == _WATCH[0]:
        _EVENTS.append((event, repr(args)[:200]))


sys.addaudithook(_hook)


class _Records(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.NOTSET)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        if _WATCH and record.thread == _WATCH[0]:
            self.records.append(record)


@pytest.fixture
def records() -> Iterator[_Records]:
    """A handler on the root logger with every level open, as a process that logs everything."""
    root = logging.getLogger()
    handler = _Records()
    saved = root.level, logging.getLogger("transitions").level, logging.root.manager.disable
    root.addHandler(handler)
    root.setLevel(logging.DEBUG)
    logging.getLogger("transitions").setLevel(logging.NOTSET)
    logging.disable(logging.NOTSET)
    try:
        yield handler
    finally:
        root.removeHandler(handler)
        root.setLevel(saved[0])
        logging.getLogger("transitions").setLevel(saved[1])
        logging.disable(saved[2])


def _watched(driver: Driver) -> list[State]:
    """Route the driver's ticks through a watched ``step``; returns the list of states seen."""
    step = driver.core.step
    seen: list[State] = []

    def watched_step(inputs: TickInputs, now: float) -> StepResult:
        _WATCH.append(threading.get_ident())
        try:
            result = step(inputs, now)
        finally:
            _WATCH.clear()
        seen.append(result.state)
        return result

    driver.core.step = watched_step  # type: ignore[method-assign]
    return seen


def _every_state(d: Driver) -> None:
    """estop -> idle -> confirming -> executing -> idle -> confirming -> home -> idle -> estop ->
    idle, with a person in the warning and the protective zone, a bus fault and refused resets."""
    hold = d.config.gestures.pointing.hold_s
    d.tick()  # boot: estop (startup)
    d.reset()  # -> idle
    d.hand = pointing()
    d.person(2.0)  # warning zone: the speed scale and the SSM limit run
    d.run(hold + 4 * DT)  # -> confirming -> executing
    d.person(None)
    d.hand = None
    d.run(d.config.control.hand_lost_timeout_s + 2 * DT)  # -> idle (hand_lost)
    d.tick(reset=True)  # a reset while not latched: refused, with an event
    d.odometry = Pose2D(1.0, 0.0, math.pi)  # away from the start pose, facing it
    d.hand = hand(Gesture.FIST)
    d.run(d.config.gestures.fist.hold_s + 4 * DT)  # -> confirming -> home
    d.hand = None
    d.run(0.5)  # homing: not hold-to-run
    d.odometry = Pose2D(0.0, 0.0, 0.0)
    d.run(4 * DT)  # -> idle (home_reached)
    d.hand = hand(Gesture.OPEN_PALM)
    d.run(4 * DT)  # -> estop (estop_gesture)
    d.hand = None
    d.faults = {Fault.BUS_ERROR}
    d.tick(reset=True)  # refused: a stopping rule is active
    d.faults = set()
    d.person(0.5)  # inside the protective zone
    d.run(4 * DT)
    d.person(5.0)  # walked out of it (seen leaving: no lost-in-zone wait)
    d.run(4 * DT)
    d.reset()  # -> idle
    d.run(4 * DT)


def test_step_does_no_io_and_logs_nothing_through_every_state(records: _Records) -> None:
    driver = Driver()
    seen = _watched(driver)
    _EVENTS.clear()

    _every_state(driver)

    assert set(seen) == set(State), f"the scenario missed {set(State) - set(seen)}"
    moves = [(e.data["from"], e.data["to"]) for e in driver.events if e.kind == "transition"]
    assert moves == [
        ("estop", "idle"), ("idle", "confirming"), ("confirming", "executing"), ("executing", "idle"),
        ("idle", "confirming"), ("confirming", "home"), ("home", "idle"), ("idle", "estop"),
        ("estop", "idle"),
    ]
    assert _EVENTS == [], "step() raised audit events (I/O, imports, exec...): " + "; ".join(
        f"{event}{args}" for event, args in _EVENTS[:10])
    assert records.records == [], [f"{r.name}: {r.getMessage()}" for r in records.records]


def test_the_audit_hook_and_the_handler_see_what_they_are_for(records: _Records) -> None:
    """The watch itself works: an ``open`` and a log record inside the window are caught."""
    _EVENTS.clear()
    _WATCH.append(threading.get_ident())
    try:
        with open(__file__, "rb"):
            pass
        logging.getLogger("transitions.core").info("from inside the window")
    finally:
        _WATCH.clear()
    assert [event for event, _ in _EVENTS if event == "open"] != []
    assert [r.getMessage() for r in records.records] == ["from inside the window"]
