"""Checks of the transition table itself (canopen ``test_p402`` style)."""

from __future__ import annotations

import logging

import pytest
from core_support import make_config
from transitions import MachineError

from supervisor.core.engine import SupervisorCore
from supervisor.core.fsm import (
    REFUSED,
    TRANSITIONS,
    FsmModel,
    Trigger,
    allowed_triggers,
    build_machine,
    next_state,
)
from supervisor.vocabulary import GestureAction, State

PAIRS = [(s, t) for s in State for t in Trigger]


@pytest.mark.parametrize(("state", "trigger"), PAIRS, ids=[f"{s}-{t}" for s, t in PAIRS])
def test_every_pair_is_handled_or_refused_exactly_once(state: State, trigger: Trigger) -> None:
    handled = trigger in allowed_triggers(state)
    refused = trigger in REFUSED[state]
    assert handled != refused


@pytest.mark.parametrize("state", [s for s in State if s is not State.ESTOP])
def test_estop_is_one_step_from_every_state(state: State) -> None:
    rows = [r for r in TRANSITIONS if r.source is state and r.dest is State.ESTOP]
    assert [(r.trigger, r.condition) for r in rows] == [(Trigger.FAILSAFE, None)]


def test_only_reset_and_auto_clear_leave_estop_and_both_land_in_idle() -> None:
    rows = {(r.trigger, r.dest) for r in TRANSITIONS if r.source is State.ESTOP}
    assert rows == {(Trigger.RESET, State.IDLE), (Trigger.AUTO_CLEAR, State.IDLE)}


def test_nothing_but_confirmation_enters_a_moving_state() -> None:
    rows = {(r.source, r.trigger) for r in TRANSITIONS if r.dest in (State.EXECUTING, State.HOME)}
    assert rows == {(State.CONFIRMING, Trigger.HOLD_ELAPSED)}


def test_the_machine_has_no_auto_transitions() -> None:
    model = FsmModel()
    build_machine(model)
    assert not [name for name in dir(model) if name.startswith("to_")]


def test_the_machine_boots_in_estop() -> None:
    model = FsmModel()
    build_machine(model)
    assert model.state == State.ESTOP.value


@pytest.mark.parametrize(("state", "trigger"), [(s, t) for s in State for t in REFUSED[s]][:20])
def test_a_refused_pair_raises_in_the_machine(state: State, trigger: Trigger) -> None:
    model = FsmModel()
    machine = build_machine(model)
    machine.set_state(state.value)
    with pytest.raises(MachineError):
        machine.events[trigger.value].trigger(model)


def test_every_trigger_is_used_by_some_row() -> None:
    assert {r.trigger for r in TRANSITIONS} == set(Trigger)


CANDIDATES = [None, *GestureAction]
ALLOWED = [(s, t, c) for s in State for t in allowed_triggers(s) for c in CANDIDATES]


@pytest.mark.parametrize(("state", "trigger", "candidate"), ALLOWED,
                         ids=[f"{s}-{t}-{c}" for s, t, c in ALLOWED])
def test_the_tick_lookup_agrees_with_the_transitions_machine(
    state: State, trigger: Trigger, candidate: GestureAction | None,
) -> None:
    # the tick uses next_state; transitions, given the same table, is the reference
    model = FsmModel()
    machine = build_machine(model)
    machine.set_state(state.value)
    model.candidate_action = candidate
    moved = machine.events[trigger.value].trigger(model)
    expected = State(model.state) if moved else None
    assert next_state(state, trigger, candidate) is expected


@pytest.mark.parametrize(("state", "trigger"), [(s, t) for s in State for t in REFUSED[s]][:20])
def test_a_refused_pair_has_no_row_for_the_lookup(state: State, trigger: Trigger) -> None:
    with pytest.raises(KeyError):
        next_state(state, trigger, None)


def test_building_a_core_leaves_the_process_loggers_alone() -> None:
    levels = {name: logging.getLogger(name).level for name in ("", "transitions", "transitions.core")}
    build_machine(FsmModel())
    SupervisorCore(make_config())
    assert {name: logging.getLogger(name).level for name in levels} == levels
