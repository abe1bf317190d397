"""The core logs nothing per tick: not itself, and not through ``transitions``.

``transitions`` logs every trigger at INFO from inside a trigger call; the tick does not call it
(``core/fsm.py: next_state`` looks the table up), so no command has to remember to silence it and
the core never changes a process-wide logger. ``test_core_step_audit.py`` watches every state.
"""

from __future__ import annotations

import logging

import pytest
from core_support import Driver, hand, pointing

from supervisor.vocabulary import Gesture, State


def test_a_step_with_a_state_change_emits_no_log_record(caplog: pytest.LogCaptureFixture) -> None:
    logging.getLogger("transitions").setLevel(logging.NOTSET)  # as in a fresh process
    driver = Driver()  # builds the machine
    caplog.set_level(logging.DEBUG)  # everything, from every logger

    driver.tick(reset=True)  # estop -> idle
    driver.hand = pointing()
    driver.tick()  # idle -> confirming
    driver.hand = hand(Gesture.OPEN_PALM)
    for _ in range(60):
        driver.tick()  # confirming -> estop (open palm)

    transitions = [e.data["to"] for e in driver.events if e.kind == "transition"]
    assert transitions == [State.IDLE, State.CONFIRMING, State.ESTOP]
    assert caplog.records == [], [f"{r.name}: {r.getMessage()}" for r in caplog.records]
