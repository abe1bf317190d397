"""One test (or parametrised family) per row of the failsafe table."""

from __future__ import annotations

import pytest
from core_support import DT, Driver, executing, hand, make_config, started

from supervisor.core.rules import RULES, RULES_BY_NAME, ClearClass, Severity, most_severe
from supervisor.vocabulary import CommandAction, Fault, Gesture, PersonEvidence, State

FAULT_RULES = [(f, f.value) for f in Fault]


def test_boots_latched_with_cause_startup() -> None:
    d = Driver()
    result = d.tick()
    assert (result.state, result.command.action, result.command.cause) == (
        State.ESTOP, CommandAction.ESTOP, "startup")


@pytest.mark.parametrize(("fault", "cause"), FAULT_RULES)
def test_each_fault_estops_in_the_tick_it_appears(fault: Fault, cause: str) -> None:
    d = executing()
    d.faults = {fault}
    result = d.tick()
    assert (result.state, result.command.action, result.command.cause) == (
        State.ESTOP, CommandAction.ESTOP, cause)


@pytest.mark.parametrize(("fault", "cause"), FAULT_RULES)
def test_fault_latch_survives_the_fault_clearing(fault: Fault, cause: str) -> None:
    d = executing()
    d.faults = {fault}
    d.tick()
    d.faults = set()
    result = d.run(1.0)
    assert (result.state, result.causes) == (State.ESTOP, (cause,))


def test_no_evidence_at_all_is_stale() -> None:
    d = started()
    d.fresh, d.evidence_t = False, None
    assert d.tick().command.cause == "stale_evidence"


def test_evidence_older_than_the_stale_timeout_estops() -> None:
    d = executing()
    d.fresh = False
    d.run(d.config.control.evidence_stale_timeout_s + 2 * DT)
    assert d.last is not None and d.last.causes == ("stale_evidence",)


def test_evidence_just_within_the_stale_timeout_is_fresh() -> None:
    d = started()
    d.fresh = False
    d.run(d.config.control.evidence_stale_timeout_s - 2 * DT)
    assert d.state is State.IDLE


def test_evidence_from_the_future_counts_as_stale() -> None:
    d = started()
    d.fresh, d.evidence_t = False, d.t + 1.0
    assert d.tick().command.cause == "stale_evidence"


def test_open_palm_estops_on_first_confident_frame() -> None:
    d = executing()
    d.hand = hand(Gesture.OPEN_PALM, 0.9)
    result = d.tick()
    assert (result.state, result.command.cause) == (State.ESTOP, "estop_gesture")


def test_open_palm_below_its_confidence_does_nothing() -> None:
    d = started()
    d.hand = hand(Gesture.OPEN_PALM, d.config.gestures.open_palm.min_confidence - 0.01)
    assert d.run(1.0).state is State.IDLE


def test_estop_gesture_with_a_hold_acts_after_it() -> None:
    d = started(make_config({"gestures": {"open_palm": {"hold_s": 0.1}}}))
    d.hand = hand(Gesture.OPEN_PALM, 0.9)
    states = [d.tick().state for _ in range(7)]  # 0.00 .. 0.12 s
    assert states.index(State.ESTOP) == 5  # at 0.10 s, not before


def test_person_in_protective_zone_stops_latched() -> None:
    d = executing()
    d.person(1.0)
    result = d.tick()
    assert (result.state, result.command.action, result.command.cause) == (
        State.ESTOP, CommandAction.STOP, "person_in_protective_zone")


def test_uncertainty_counts_towards_the_person() -> None:
    d = executing()
    d.persons = (PersonEvidence(1.3, uncertainty_m=0.2),)  # 1.1 m at one sigma: inside 1.2 m
    assert d.tick().state is State.ESTOP


def test_the_nearest_of_several_persons_counts() -> None:
    d = executing()
    d.persons = (PersonEvidence(5.0), PersonEvidence(0.9), PersonEvidence(3.0))
    assert d.tick().command.cause == "person_in_protective_zone"


@pytest.mark.parametrize(("distance", "scale"), [(2.5, 1.0), (1.85, 0.6), (1.2 + 1.3 / 4, 0.4), (6.0, 1.0)])
def test_warning_zone_scales_the_twist_linearly(distance: float, scale: float) -> None:
    d = executing()
    d.person(distance)
    result = d.tick()
    twist = d.config.gestures.pointing.twist_for(result.command.direction)
    assert twist is not None
    assert (result.speed_scale, result.command.angular) == pytest.approx((scale, twist.angular * scale))


def test_warning_zone_is_reported_as_a_slow_cause() -> None:
    d = executing()
    d.person(2.0)
    result = d.tick()
    assert (result.state, result.causes) == (State.EXECUTING, ("person_in_warning_zone",))


def test_person_lost_inside_the_zone_keeps_it_stopped() -> None:
    d = executing()
    d.person(1.0)
    d.tick()
    d.person(None)  # lost from view while inside
    d.run(5.0)
    refused = d.reset()
    assert (refused.state, d.kinds("reset")[-1]["accepted"]) == (State.ESTOP, False)


def test_person_seen_outside_again_lets_a_reset_through() -> None:
    d = executing()
    d.person(1.0)
    d.tick()
    d.person(None)
    d.run(1.0)
    d.person(3.0)
    d.tick()
    assert d.reset().state is State.IDLE


def test_lost_in_zone_timeout_clears_with_nobody_in_view() -> None:
    d = executing(config=make_config({"proximity": {"lost_in_zone_timeout_s": 2.0}}))
    d.person(1.0)
    d.tick()
    d.person(None)
    d.run(2.0 + DT)
    assert d.reset().state is State.IDLE


def test_lost_in_zone_timeout_not_yet_elapsed_refuses_reset() -> None:
    d = executing(config=make_config({"proximity": {"lost_in_zone_timeout_s": 2.0}}))
    d.person(1.0)
    d.tick()
    d.person(None)
    d.run(1.5)
    assert d.reset().state is State.ESTOP


def test_proximity_stop_needs_a_reset_by_default() -> None:
    d = executing()
    d.person(1.0)
    d.tick()
    d.person(None)
    d.person(5.0)
    assert d.run(30.0).state is State.ESTOP


def test_proximity_stop_auto_clears_when_configured() -> None:
    d = executing(config=make_config({"proximity": {"auto_clear_after_s": 1.0}}))
    d.person(1.0)
    d.tick()
    d.person(5.0)
    d.run(1.0 - 2 * DT)
    assert d.state is State.ESTOP  # not yet: the zone must stay empty for the whole second
    d.run(3 * DT)
    assert (d.state, d.kinds("transition")[-1]["cause"]) == (State.IDLE, "auto_clear")


def test_auto_clear_does_not_clear_a_fault_latched_with_it() -> None:
    d = executing(config=make_config({"proximity": {"auto_clear_after_s": 0.5}}))
    d.person(1.0)
    d.faults = {Fault.BUS_ERROR}
    d.tick()
    d.person(None)
    d.person(5.0)
    d.faults = set()
    assert (d.run(2.0).state, d.core.latched_causes) == (State.ESTOP, ("bus_error",))


def test_most_severe_wins_and_ties_go_to_the_table_order() -> None:
    stop, bus, stall = (RULES_BY_NAME[n] for n in ("person_in_protective_zone", "bus_error", "camera_stall"))
    assert (most_severe([stop, stall, bus]), most_severe([stop])) == (bus, stop)


def test_estop_command_reports_the_most_severe_latched_cause() -> None:
    d = executing()
    d.person(1.0)
    d.tick()
    d.faults = {Fault.DRIVE_FAULT}
    result = d.tick()
    assert (result.command.action, result.command.cause) == (CommandAction.ESTOP, "drive_fault")


def test_table_shape() -> None:
    names = [r.name for r in RULES]
    expected = {
        "person_in_protective_zone", "person_in_warning_zone", "stale_evidence", "camera_stall",
        "perception_error", "bus_error", "drive_heartbeat_lost", "drive_fault", "estop_gesture", "startup",
        "remote_estop",
        "drive_config",
    }
    assert (len(names), set(names)) == (len(set(names)), expected)


def test_every_fault_value_has_a_rule_named_after_it() -> None:
    assert {f.value for f in Fault} <= set(RULES_BY_NAME)


def test_clear_classes() -> None:
    classes = {r.name: r.clear for r in RULES}
    assert classes.pop("person_in_protective_zone") is ClearClass.AUTO_AFTER_CLEAR_TIME
    assert classes.pop("person_in_warning_zone") is ClearClass.WHEN_INACTIVE
    assert set(classes.values()) == {ClearClass.ON_RESET}


def test_only_the_warning_zone_does_not_latch() -> None:
    assert [r.name for r in RULES if not r.severity.latches] == ["person_in_warning_zone"]
    assert RULES_BY_NAME["person_in_warning_zone"].severity is Severity.SLOW


def test_standing_on_the_warning_edge_does_not_flap() -> None:
    d = executing()
    for i in range(20):  # noise of +-3 cm around the warning distance
        d.person(2.5 + (0.03 if i % 2 else -0.03))
        d.tick()
    assert [e["cause"] for e in d.kinds("fault")] == ["person_in_warning_zone"]


def test_protective_zone_is_left_only_beyond_the_hysteresis() -> None:
    d = executing(config=make_config({"proximity": {"auto_clear_after_s": 0.0}}))
    d.person(1.19)
    d.tick()
    d.person(1.23)  # out of 1.2 m but within its 5 cm hysteresis: still inside
    d.run(0.5)
    assert d.state is State.ESTOP
    d.person(1.3)
    d.tick()
    assert d.state is State.IDLE
