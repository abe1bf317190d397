"""Hypothesis: safety invariants of the decision core over random timelines.

A timeline is a list of segments (how many 50 Hz ticks, which hand, which person, which faults,
a reset pulse, whether evidence is fresh); every tick of every segment is checked.
"""

from __future__ import annotations

from dataclasses import dataclass

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from unit.core_support import FAST_STOPPING_ROBOT, HARD_QUICK_STOP

from supervisor.config.schema import SupervisorConfig
from supervisor.core.engine import SupervisorCore
from supervisor.files.config_file import load_config
from supervisor.vocabulary import (
    CommandAction,
    Direction,
    Fault,
    Gesture,
    GestureAction,
    HandEvidence,
    PersonEvidence,
    Pose2D,
    State,
    StepResult,
    TickInputs,
)

DT = 0.02
CONFIG = load_config(overrides={
    "proximity": {"mode": "explicit", "protective_distance_m": 1.2, "warning_distance_m": 2.5,
                  "separation": FAST_STOPPING_ROBOT},
    "can": HARD_QUICK_STOP,
    # short holds and durations so random timelines reach every state often (a reset is held
    # at least 1 s: shorter is refused by the safety design)
    "gestures": {"pointing": {"hold_s": 0.2}, "fist": {"hold_s": 0.2}, "thumbs_up": {"hold_s": 1.0}},
    "control": {"max_duration_s": 3.0, "home": {"timeout_s": 4.0}},
})
MOVING = (State.EXECUTING, State.HOME)


@dataclass(frozen=True)
class Segment:
    ticks: int
    hand: HandEvidence | None
    person_m: float | None
    faults: frozenset[Fault]
    reset: bool
    fresh: bool
    pose: Pose2D
    reset_at: int = 0  # which tick of the segment carries the reset pulse


ENABLED = [Direction.N, Direction.NE, Direction.E, Direction.W, Direction.NW]
confident_pointing = st.builds(HandEvidence, st.just(Gesture.POINTING), st.floats(0.7, 1.0),
                               st.sampled_from(ENABLED))
hands = st.one_of(  # weighted towards the hands that move the robot, so every state is reached
    st.none(),
    confident_pointing,
    confident_pointing,
    st.builds(HandEvidence, st.sampled_from([Gesture.FIST, Gesture.THUMBS_UP]), st.floats(0.8, 1.0)),
    st.builds(HandEvidence, st.sampled_from(list(Gesture)), st.floats(0.0, 1.0),
              st.one_of(st.none(), st.sampled_from(list(Direction)))),
)
rarely = st.sampled_from([False] * 5 + [True])
segments = st.builds(
    Segment,
    ticks=st.integers(1, 40),
    hand=hands,
    person_m=st.one_of(st.none(), st.none(), st.floats(2.0, 6.0), st.floats(0.0, 6.0)),
    faults=st.one_of(st.just(frozenset()), st.just(frozenset()), st.just(frozenset()),
                     st.frozensets(st.sampled_from(list(Fault)), min_size=1, max_size=2)),
    reset=st.booleans(),
    fresh=rarely.map(lambda stale: not stale),
    pose=st.builds(Pose2D, st.floats(-2, 2), st.floats(-2, 2), st.floats(-3.1, 3.1)),
    reset_at=st.integers(0, 39),
)
timelines = st.lists(segments, min_size=1, max_size=30)


@dataclass
class Tick:
    t: float
    inputs: TickInputs
    result: StepResult


def run(timeline: list[Segment], config: SupervisorConfig = CONFIG) -> list[Tick]:
    core = SupervisorCore(config)
    out: list[Tick] = []
    t, evidence_t = 0.0, None
    for seg in timeline:
        for i in range(seg.ticks):
            if seg.fresh:
                evidence_t = t
            inputs = TickInputs(
                evidence_t=evidence_t,
                hand=seg.hand,
                persons=() if seg.person_m is None else (PersonEvidence(seg.person_m),),
                faults=seg.faults,
                reset_requested=seg.reset and i == seg.reset_at % seg.ticks,
                odometry=seg.pose,
            )
            out.append(Tick(t, inputs, core.step(inputs, t)))
            t = round(t + DT, 9)
    return out


def _confident_enabled_pointing(inputs: TickInputs, config: SupervisorConfig) -> bool:
    h = inputs.hand
    binding = config.gestures.pointing
    return (h is not None and h.gesture is Gesture.POINTING and h.confidence >= binding.min_confidence
            and binding.twist_for(h.direction) is not None)


def _held(tick: Tick, config: SupervisorConfig = CONFIG) -> Gesture | None:
    """The gesture the core counts as held at this tick (fresh evidence, confident, mapped)."""
    h, t_ev = tick.inputs.hand, tick.inputs.evidence_t
    if h is None or t_ev is None or tick.t - t_ev > config.control.evidence_stale_timeout_s:
        return None
    binding = config.gestures.binding(h.gesture)
    return h.gesture if binding is not None and h.confidence >= binding.min_confidence else None


SETTINGS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(timelines)
def test_safety_invariants(timeline: list[Segment]) -> None:
    ticks = run(timeline)
    hold = CONFIG.gestures.pointing.hold_s
    idle_since = 0
    for k, tick in enumerate(ticks):
        r = tick.result
        cmd = r.command
        # no motion command outside executing/home
        if cmd.is_motion or cmd.action in (CommandAction.NAVIGATE, CommandAction.HOME):
            assert r.state in MOVING, (tick.t, r)
        # no motion while latched; the latch commands stop or estop
        if r.state is State.ESTOP:
            assert not cmd.is_motion and cmd.action in (CommandAction.STOP, CommandAction.ESTOP)
        # e-stop within the tick of any fault
        if tick.inputs.faults:
            assert r.state is State.ESTOP, (tick.t, tick.inputs.faults, r)
        # never beyond the configured limits
        assert abs(cmd.linear) <= CONFIG.control.max_linear_mps
        assert abs(cmd.angular) <= CONFIG.control.max_angular_radps
        # no navigate before its hold time: confident, enabled pointing on every tick of the hold
        entered = [e for e in r.events if e.kind == "transition" and e.data["to"] == "executing"]
        if entered:
            window = [x for x in ticks[: k + 1] if x.t >= tick.t - hold - 1e-9]
            assert tick.t - ticks[0].t >= hold - 1e-9
            assert all(_confident_enabled_pointing(x.inputs, CONFIG) for x in window), tick.t
        # motion starts only from a gesture shown after idle began: a reset, a timeout or a stop
        # never restarts motion from a gesture that was held through it
        if any(e.kind == "transition" and e.data["to"] in ("executing", "home") for e in r.events):
            start = k
            while start > 0 and _held(ticks[start - 1]) is _held(tick) is not None:
                start -= 1
            assert start >= idle_since, (tick.t, ticks[idle_since].t)
        if any(e.kind == "transition" and e.data["to"] == "idle" for e in r.events):
            idle_since = k
        # the latch is left only by an accepted reset in that very tick
        left = [e for e in r.events if e.kind == "transition" and e.data["from"] == "estop"]
        if left:
            assert any(e.kind == "reset" and e.data["accepted"] for e in r.events)
            assert r.state is State.IDLE and not cmd.is_motion


motionless_hands = st.one_of(
    st.none(),
    st.builds(HandEvidence,
              st.sampled_from([Gesture.PEACE, Gesture.UNKNOWN, Gesture.THUMBS_UP, Gesture.OPEN_PALM]),
              st.floats(0.0, 1.0)),
    # pointing the disabled ways, or pointing too unsure to count
    st.builds(HandEvidence, st.just(Gesture.POINTING), st.floats(0.0, 1.0),
              st.sampled_from([Direction.S, Direction.SE, Direction.SW])),
    st.builds(HandEvidence, st.just(Gesture.POINTING), st.floats(0.0, 0.69),
              st.sampled_from(list(Direction))),
)


@SETTINGS
@given(st.lists(st.builds(
    Segment, ticks=st.integers(1, 60), hand=motionless_hands,
    person_m=st.one_of(st.none(), st.floats(0.0, 6.0)),
    faults=st.just(frozenset()), reset=st.booleans(), fresh=st.just(True), pose=st.just(Pose2D()),
), min_size=1, max_size=20))
def test_no_command_for_an_unmapped_gesture(timeline: list[Segment]) -> None:
    ticks = run(timeline)
    moving = [x.t for x in ticks if x.result.command.action in (CommandAction.NAVIGATE, CommandAction.HOME)]
    assert moving == []


@settings(max_examples=30, deadline=None)
@given(timelines)
def test_same_inputs_same_outputs(timeline: list[Segment]) -> None:
    first = [x.result for x in run(timeline)]
    assert first == [x.result for x in run(timeline)]


def test_unmapped_gesture_map_is_what_the_test_assumes() -> None:
    g = CONFIG.gestures
    assert (g.peace.action, g.thumbs_up.action, g.open_palm.action) == (
        GestureAction.NONE, GestureAction.RESET, GestureAction.ESTOP)
    disabled = [d for d in Direction if g.pointing.twist_for(d) is None]
    assert disabled == [Direction.SE, Direction.S, Direction.SW]
    assert g.pointing.min_confidence == 0.7
