"""The controller state machine, declared as data; checked and drawn with ``transitions`` (pure).

The tick does not go through the library: :func:`next_state` looks the (state, trigger) pair up
in :data:`TRANSITIONS` and evaluates the row's guard from :data:`GUARDS`. ``transitions`` (which
logs every trigger from inside the call, on a process-wide logger) is used where the table is
checked: :func:`build_machine` builds the same table as a ``Machine`` with ``auto_transitions``
off (no ``to_<state>()`` back door around the guards) and invalid triggers raising, and
``tests/unit/test_core_fsm_table.py`` fires every (state, trigger, candidate) through both and
asserts they agree. Timers (hold, hand lost, max duration) are computed by the core from the
injected ``now``, never with ``Timeout`` states (those use threads).

Every (state, trigger) pair is either a row of :data:`TRANSITIONS` or listed in :data:`REFUSED`;
the same test module checks that the two cover all pairs exactly once.
"""

from __future__ import annotations

from collections.abc import Callable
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


# A row's guard, by the name the table (and the drawing) gives it: true for the candidate's action.
GUARDS: dict[str, Callable[[GestureAction | None], bool]] = {
    "confirms_navigate": lambda candidate: candidate is GestureAction.NAVIGATE,
    "confirms_home": lambda candidate: candidate is GestureAction.HOME,
}

_ROWS: dict[tuple[State, Trigger], tuple[TransitionRow, ...]] = {}
for _row in TRANSITIONS:
    _ROWS[_row.source, _row.trigger] = (*_ROWS.get((_row.source, _row.trigger), ()), _row)
_ALLOWED: dict[State, frozenset[Trigger]] = {
    state: frozenset(trigger for source, trigger in _ROWS if source is state) for state in State
}


def allowed_triggers(state: State) -> frozenset[Trigger]:
    """Triggers that have a row for ``state``."""
    return _ALLOWED[state]


def next_state(state: State, trigger: Trigger, candidate: GestureAction | None) -> State | None:
    """Where ``trigger`` moves ``state``: the first row whose guard holds, ``None`` if none does.

    Tick-path: a dictionary lookup, no library call, no logging.

    Raises:
        KeyError: the pair has no row (it is in :data:`REFUSED`; the core never fires it).
    """
    for row in _ROWS[state, trigger]:
        if row.condition is None or GUARDS[row.condition](candidate):
            return row.dest
    return None


class FsmModel:
    """The object a ``transitions`` machine drives (checks only). Holds state and candidate."""

    state: str

    def __init__(self) -> None:
        self.candidate_action: GestureAction | None = None

    def confirms_navigate(self) -> bool:
        return GUARDS["confirms_navigate"](self.candidate_action)

    def confirms_home(self) -> bool:
        return GUARDS["confirms_home"](self.candidate_action)


def build_machine(model: FsmModel) -> Machine:
    """:data:`TRANSITIONS` as a ``transitions`` machine for ``model``, booting in ``estop``.

    Setup-path, for checking the table (the tick uses :func:`next_state`). The library logs every
    trigger on its own logger; this function leaves that logger alone: the level of a
    process-wide logger is the process's choice (``cli`` sets up logging), not the core's.

    Raises:
        ValueError: the table names an unknown state or guard (a programming error).
    """
    unknown = {row.condition for row in TRANSITIONS if row.condition and row.condition not in GUARDS}
    if unknown:
        raise ValueError(f"transition guards without a definition: {sorted(unknown)}")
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
