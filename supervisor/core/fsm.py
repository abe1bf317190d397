"""The controller state machine, declared as data and built with ``transitions`` (pure).

The library only bookkeeps the state: ``auto_transitions`` is off (no ``to_<state>()`` back door
around the guards), invalid triggers raise, and there are no callbacks with effects, so nothing
needs rolling back. Timers (hold, hand lost, max duration) are computed by the core from the
injected ``now``, never with ``Timeout`` states (those use threads).

Every (state, trigger) pair is either a row of :data:`TRANSITIONS` or listed in :data:`REFUSED`;
``tests/unit/test_core_fsm_table.py`` checks that the two cover all pairs exactly once.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from enum import StrEnum

from transitions import Machine

from supervisor.vocabulary import GestureAction, State


class Trigger(StrEnum):
    """Why the controller changes state; the trigger name is the transition's cause."""

    GESTURE_SEEN = "gesture_seen"  # a mapped navigate/home gesture appears (idle)
    GESTURE_CHANGED = "gesture_changed"  # another gesture replaced the candidate
    GESTURE_LOST = "gesture_lost"  # the candidate is gone, unsure or points a disabled way
    HOLD_ELAPSED = "hold_elapsed"  # the candidate was held for its hold time
    HAND_LOST = "hand_lost"  # executing: the commanding gesture missing for hand_lost_timeout
    MAX_DURATION = "max_duration"  # executing: control.max_duration_s reached
    STOP_GESTURE = "stop_gesture"  # a gesture mapped to stop was held
    HOME_REACHED = "home_reached"  # home: at the start pose
    HOME_TIMEOUT = "home_timeout"  # home: control.home.timeout_s reached
    ODOMETRY_MISSING = "odometry_missing"  # home: no pose to drive back from
    FAILSAFE = "failsafe"  # a latching failsafe rule is active (cause: the rule's name)
    RESET = "reset"  # an accepted reset request
    AUTO_CLEAR = "auto_clear"  # every latched cause cleared by itself (proximity clear class)


@dataclass(frozen=True, slots=True)
class TransitionRow:
    """One row: ``trigger`` moves ``source`` to ``dest`` when ``condition`` (model method) holds."""

    trigger: Trigger
    source: State
    dest: State
    condition: str | None = None


_MOVING = (State.IDLE, State.CONFIRMING, State.EXECUTING, State.HOME)

TRANSITIONS: tuple[TransitionRow, ...] = (
    TransitionRow(Trigger.GESTURE_SEEN, State.IDLE, State.CONFIRMING),
    TransitionRow(Trigger.GESTURE_CHANGED, State.CONFIRMING, State.IDLE),
    TransitionRow(Trigger.GESTURE_LOST, State.CONFIRMING, State.IDLE),
    TransitionRow(Trigger.HOLD_ELAPSED, State.CONFIRMING, State.EXECUTING, "confirms_navigate"),
    TransitionRow(Trigger.HOLD_ELAPSED, State.CONFIRMING, State.HOME, "confirms_home"),
    TransitionRow(Trigger.HAND_LOST, State.EXECUTING, State.IDLE),
    TransitionRow(Trigger.MAX_DURATION, State.EXECUTING, State.IDLE),
    TransitionRow(Trigger.STOP_GESTURE, State.EXECUTING, State.IDLE),
    TransitionRow(Trigger.STOP_GESTURE, State.HOME, State.IDLE),
    TransitionRow(Trigger.HOME_REACHED, State.HOME, State.IDLE),
    TransitionRow(Trigger.HOME_TIMEOUT, State.HOME, State.IDLE),
    TransitionRow(Trigger.ODOMETRY_MISSING, State.HOME, State.IDLE),
    # e-stop is one step away from every state
    *(TransitionRow(Trigger.FAILSAFE, source, State.ESTOP) for source in _MOVING),
    # ... and only a reset or the proximity clear class leaves it, always to idle
    TransitionRow(Trigger.RESET, State.ESTOP, State.IDLE),
    TransitionRow(Trigger.AUTO_CLEAR, State.ESTOP, State.IDLE),
)

_T = Trigger
# Pairs deliberately without a transition: the core never fires them, and the machine would raise.
REFUSED: dict[State, frozenset[Trigger]] = {
    State.IDLE: frozenset({
        _T.GESTURE_CHANGED, _T.GESTURE_LOST, _T.HOLD_ELAPSED,  # nothing to confirm
        _T.HAND_LOST, _T.MAX_DURATION, _T.STOP_GESTURE,  # not moving
        _T.HOME_REACHED, _T.HOME_TIMEOUT, _T.ODOMETRY_MISSING,  # not homing
        _T.RESET, _T.AUTO_CLEAR,  # not latched
    }),
    State.CONFIRMING: frozenset({
        _T.GESTURE_SEEN,  # already confirming one
        _T.HAND_LOST, _T.MAX_DURATION,  # not moving: a lost candidate is GESTURE_LOST
        _T.STOP_GESTURE,  # a stop gesture replaces the candidate: GESTURE_CHANGED
        _T.HOME_REACHED, _T.HOME_TIMEOUT, _T.ODOMETRY_MISSING,
        _T.RESET, _T.AUTO_CLEAR,
    }),
    State.EXECUTING: frozenset({
        _T.GESTURE_SEEN, _T.GESTURE_CHANGED, _T.GESTURE_LOST, _T.HOLD_ELAPSED,  # hold-to-run
        _T.HOME_REACHED, _T.HOME_TIMEOUT, _T.ODOMETRY_MISSING,
        _T.RESET, _T.AUTO_CLEAR,
    }),
    State.HOME: frozenset({
        _T.GESTURE_SEEN, _T.GESTURE_CHANGED, _T.GESTURE_LOST, _T.HOLD_ELAPSED,  # runs to the end
        _T.HAND_LOST, _T.MAX_DURATION,  # home is not hold-to-run; it has its own timeout
        _T.RESET, _T.AUTO_CLEAR,
    }),
    State.ESTOP: frozenset({
        _T.GESTURE_SEEN, _T.GESTURE_CHANGED, _T.GESTURE_LOST, _T.HOLD_ELAPSED,  # latched
        _T.HAND_LOST, _T.MAX_DURATION, _T.STOP_GESTURE,
        _T.HOME_REACHED, _T.HOME_TIMEOUT, _T.ODOMETRY_MISSING,
        _T.FAILSAFE,  # already latched: a new cause joins the latch
    }),
}  # fmt: skip


class FsmModel:
    """The object ``transitions`` drives. Holds the state and the candidate for the guards."""

    state: str

    def __init__(self) -> None:
        self.candidate_action: GestureAction | None = None

    def confirms_navigate(self) -> bool:
        return self.candidate_action is GestureAction.NAVIGATE

    def confirms_home(self) -> bool:
        return self.candidate_action is GestureAction.HOME


def allowed_triggers(state: State) -> frozenset[Trigger]:
    """Triggers that have a row for ``state``."""
    return frozenset(row.trigger for row in TRANSITIONS if row.source is state)


def build_machine(model: FsmModel) -> Machine:
    """A ``transitions`` machine for ``model``, booting in ``estop``.

    ``transitions`` logs every trigger and callback at INFO from inside ``step()``; the core logs
    nothing per tick, so its logger is raised to WARNING here, where the machine is built (the
    edges log what matters: the loop logs each transition once).

    Raises:
        ValueError: the table names an unknown state (a programming error).
    """
    logging.getLogger("transitions").setLevel(logging.WARNING)
    return Machine(
        model=model,
        states=[s.value for s in State],
        transitions=[
            {
                "trigger": row.trigger.value,
                "source": row.source.value,
                "dest": row.dest.value,
                **({"conditions": [row.condition]} if row.condition else {}),
            }
            for row in TRANSITIONS
        ],
        initial=State.ESTOP.value,
        auto_transitions=False,
        ignore_invalid_triggers=False,
        queued=False,
    )
