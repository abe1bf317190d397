"""Properties of the frames the loop puts on the bus, over random timelines (hypothesis).

Whatever the hands, drive faults, heartbeat losses and resets: a drive is only ever powered up or
given a velocity in a tick whose core state allows motion, except the controlled stop that ends
a motion (still enabled, never latched, the demand only shrinking); and the tick that decides an
e-stop sends the EStop frame and zero velocity to both drives.
"""

from __future__ import annotations

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from supervisor.actuation.cia402 import Controlword
from supervisor.vocabulary import Direction, Gesture, HandEvidence, State

from .harness import StaticSource, build_harness

HANDS = st.one_of(
    st.none(),
    st.builds(HandEvidence, st.just(Gesture.POINTING), st.floats(0.5, 1.0), st.sampled_from(list(Direction))),
    st.builds(
        HandEvidence, st.sampled_from([Gesture.FIST, Gesture.OPEN_PALM, Gesture.PEACE]), st.floats(0.5, 1.0)
    ),
)
ACTIONS = st.lists(
    st.tuples(
        st.integers(1, 60),  # ticks to run after the change
        HANDS,
        st.sampled_from(["none", "reset", "drive_fault", "heartbeat_off", "heartbeat_on"]),
    ),
    min_size=1,
    max_size=8,
)
MOTION_STATES = {State.EXECUTING, State.HOME}
POWERING = {Controlword.SHUTDOWN, Controlword.SWITCH_ON, Controlword.ENABLE_OPERATION}
POINT_N = HandEvidence(Gesture.POINTING, 0.95, Direction.N)
MOVED: list[bool] = []  # per example: did the drives move at all (the property is not vacuous)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@example([(80, POINT_N, "none"), (30, POINT_N, "drive_fault"), (20, None, "reset")])
@example([(80, POINT_N, "none"), (30, POINT_N, "heartbeat_off"), (30, None, "heartbeat_on")])
@given(ACTIONS)
def test_no_power_or_velocity_outside_executing_and_home(
    actions: list[tuple[int, HandEvidence | None, str]],
) -> None:
    source = StaticSource()
    h = build_harness(source)
    try:
        h.run_until(lambda r: not r.inputs.faults, max_ticks=20)
        source.reset_next = True
        for ticks, hand, event in actions:
            source.hand = hand
            if event == "reset":
                source.reset_next = True
            elif event == "drive_fault":
                h.sims[0].raise_fault()
            elif event == "heartbeat_off":
                h.sims[1].inject.heartbeat_off = True
            elif event == "heartbeat_on":
                h.sims[1].inject.heartbeat_off = False
            h.run_ticks(ticks)
        by_tick = {r.index: r for r in h.records}
        for node in (h.cfg.can.left_node_id, h.cfg.can.right_node_id):
            previous_velocity = 0
            for tick, pdo in h.rpdos(node, own=True):
                record = by_tick.get(tick)
                if record is None:
                    continue
                moving = pdo.target_velocity != 0 or pdo.controlword in POWERING
                if moving and record.result.state not in MOTION_STATES:  # the controlled stop ramp
                    assert record.result.state is not State.ESTOP, (tick, pdo)
                    assert pdo.controlword == Controlword.ENABLE_OPERATION, (tick, record.result.state, pdo)
                    assert abs(pdo.target_velocity) <= abs(previous_velocity), (tick, pdo, previous_velocity)
                if record.result.state is State.ESTOP:
                    assert pdo.target_velocity == 0 and pdo.controlword not in POWERING, (tick, pdo)
                previous_velocity = pdo.target_velocity
        MOVED.append(any(p.target_velocity for _, p in h.rpdos(h.cfg.can.left_node_id, own=True)))
        previous = None
        for record in h.records:
            if record.result.state is State.ESTOP and previous is not State.ESTOP:
                sent = [f for f in h.tx if f.tick == record.index]
                assert any(f.arbitration_id == h.codec.estop_id for f in sent), record.index
            previous = record.result.state
    finally:
        h.close()


def test_the_random_timelines_did_move_the_robot_sometimes() -> None:
    if not MOVED:
        test_no_power_or_velocity_outside_executing_and_home()
    assert any(MOVED), "no example ever moved: the property above would be vacuous"
