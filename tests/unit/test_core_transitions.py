"""One test per transition of the controller, plus the hold-to-run and re-arm rules."""

from __future__ import annotations

import math

import pytest
from core_support import DT, Driver, executing, hand, make_config, pointing, started

from supervisor.vocabulary import CommandAction, Direction, Fault, Gesture, Pose2D, State


def last_transition(d: Driver) -> tuple[object, object, object]:
    t = d.kinds("transition")[-1]
    return t["from"], t["to"], t["cause"]


# --- idle / confirming ----------------------------------------------------------------------


def test_idle_to_confirming_when_a_mapped_gesture_appears() -> None:
    d = started()
    d.hand = pointing()
    d.tick()
    assert last_transition(d) == ("idle", "confirming", "gesture_seen")


@pytest.mark.parametrize("gesture", [Gesture.PEACE, Gesture.UNKNOWN, Gesture.THUMBS_UP])
def test_gestures_without_motion_never_confirm(gesture: Gesture) -> None:
    d = started()
    d.hand = hand(gesture)
    assert d.run(3.0).state is State.IDLE


def test_pointing_a_disabled_direction_never_confirms() -> None:
    d = started()
    d.hand = pointing(Direction.S)  # disabled in default.yaml
    assert d.run(3.0).state is State.IDLE


def test_low_confidence_never_confirms() -> None:
    d = started()
    d.hand = pointing(confidence=d.config.gestures.pointing.min_confidence - 0.05)
    assert d.run(3.0).state is State.IDLE


def test_confirming_to_idle_when_the_candidate_is_lost() -> None:
    d = started()
    d.hand = pointing()
    d.run(0.5)
    d.hand = None
    d.tick()
    assert last_transition(d) == ("confirming", "idle", "gesture_lost")


def test_confirming_to_idle_when_the_candidate_changes() -> None:
    d = started()
    d.hand = pointing()
    d.run(0.5)
    d.hand = hand(Gesture.FIST)
    d.tick()
    assert last_transition(d) == ("confirming", "idle", "gesture_changed")


def test_confirming_to_idle_when_pointing_turns_to_a_disabled_direction() -> None:
    d = started()
    d.hand = pointing(Direction.E)
    d.run(0.5)
    d.hand = pointing(Direction.S)
    d.tick()
    assert last_transition(d) == ("confirming", "idle", "gesture_lost")


def test_confirming_to_executing_exactly_at_the_hold_time() -> None:
    d = started()
    d.hand = pointing()
    hold = d.config.gestures.pointing.hold_s
    d.run(hold)  # ticks at 0 .. hold - DT after the gesture appeared
    assert d.state is State.CONFIRMING
    d.tick()
    assert last_transition(d) == ("confirming", "executing", "hold_elapsed")


def test_a_changed_gesture_starts_its_own_hold() -> None:
    d = started()
    d.hand = pointing()
    d.run(0.9)
    d.hand = hand(Gesture.FIST)
    d.run(0.5)  # fist seen for 0.5 s only
    assert d.state is State.CONFIRMING and d.last is not None and not d.last.command.is_motion


def test_confirming_to_home() -> None:
    d = started()
    d.odometry = Pose2D(1.0, 0.0, 0.0)  # away from the start pose (the first odometry seen)
    d.hand = hand(Gesture.FIST)
    d.run(d.config.gestures.fist.hold_s + DT)
    assert last_transition(d) == ("confirming", "home", "hold_elapsed")


def test_zero_hold_navigate_executes_on_the_first_frame() -> None:
    d = started(make_config({"gestures": {"pointing": {"hold_s": 0.0}}}))
    d.hand = pointing()
    assert d.tick().state is State.EXECUTING


# --- executing ------------------------------------------------------------------------------


def test_executing_commands_the_pointed_twist() -> None:
    d = executing(Direction.NW)
    twist = d.config.gestures.pointing.twist_for(Direction.NW)
    assert twist is not None and d.last is not None
    cmd = d.last.command
    assert (cmd.action, cmd.direction, cmd.linear, cmd.angular) == (
        CommandAction.NAVIGATE, Direction.NW, twist.linear, twist.angular)


def test_direction_may_change_within_the_same_gesture() -> None:
    d = executing(Direction.E)
    d.hand = pointing(Direction.W)
    result = d.tick()
    assert (result.state, result.command.direction) == (State.EXECUTING, Direction.W)


def test_a_disabled_direction_while_executing_stops_the_motion_at_once() -> None:
    d = executing(Direction.E)
    d.hand = pointing(Direction.S)
    result = d.tick()
    assert (result.state, result.command.is_motion) == (State.EXECUTING, False)


def test_short_dropout_is_bridged() -> None:
    d = executing()
    d.hand = None
    result = d.run(d.config.control.hand_lost_timeout_s - 2 * DT)
    assert (result.state, result.command.is_motion) == (State.EXECUTING, True)


def test_executing_to_idle_after_hand_lost_timeout() -> None:
    d = executing()
    d.hand = None
    d.run(d.config.control.hand_lost_timeout_s + DT)
    assert (last_transition(d), d.last.command.action if d.last else None) == (
        ("executing", "idle", "hand_lost"), CommandAction.STOP)


def test_another_gesture_counts_as_the_hand_lost() -> None:
    d = executing()
    d.hand = hand(Gesture.PEACE)
    d.run(d.config.control.hand_lost_timeout_s + DT)
    assert last_transition(d) == ("executing", "idle", "hand_lost")


def test_executing_to_idle_after_max_duration() -> None:
    d = executing(config=make_config({"control": {"max_duration_s": 2.0}}))
    d.run(2.0)
    assert last_transition(d) == ("executing", "idle", "max_duration")


def test_after_max_duration_the_still_held_gesture_does_not_restart() -> None:
    d = executing(config=make_config({"control": {"max_duration_s": 2.0}}))
    assert d.run(6.0).state is State.IDLE


def test_released_and_shown_again_confirms_again() -> None:
    d = executing(config=make_config({"control": {"max_duration_s": 2.0}}))
    d.run(2.1)
    d.hand = None
    d.tick()
    d.hand = pointing()
    d.tick()
    assert d.state is State.CONFIRMING


def test_stop_gesture_ends_executing() -> None:
    d = executing(config=make_config({"gestures": {"peace": {"action": "stop", "hold_s": 0.2}}}))
    d.hand = hand(Gesture.PEACE)
    d.run(0.2 + DT)
    assert last_transition(d) == ("executing", "idle", "stop_gesture")


# --- home -----------------------------------------------------------------------------------


def homing(start: Pose2D, now: Pose2D, overrides: dict[str, object] | None = None) -> Driver:
    d = Driver(make_config(overrides), odometry=start)
    d.reset()
    d.odometry = now
    d.hand = hand(Gesture.FIST)
    d.run(d.config.gestures.fist.hold_s + DT)
    d.hand = None
    return d


def test_home_drives_towards_the_start_pose() -> None:
    d = homing(Pose2D(), Pose2D(1.0, 0.0, math.pi))  # facing the start, 1 m away
    result = d.tick()
    assert (result.state, result.command.action, result.command.linear > 0) == (
        State.HOME, CommandAction.HOME, True)


def test_home_to_idle_when_reached() -> None:
    d = homing(Pose2D(), Pose2D(1.0, 0.0, math.pi))
    d.odometry = Pose2D(0.01, 0.0, 0.02)
    d.tick()
    assert last_transition(d) == ("home", "idle", "home_reached")


def test_home_to_idle_without_odometry() -> None:
    d = homing(Pose2D(), Pose2D(1.0, 0.0, math.pi))
    d.odometry = None
    d.tick()
    assert last_transition(d) == ("home", "idle", "odometry_missing")


def test_home_timeout() -> None:
    d = homing(Pose2D(), Pose2D(1.0, 0.0, math.pi), {"control": {"home": {"timeout_s": 1.0}}})
    d.run(1.0)
    assert last_transition(d) == ("home", "idle", "home_timeout")


def test_home_is_not_hold_to_run() -> None:
    d = homing(Pose2D(), Pose2D(1.0, 0.0, math.pi))
    assert d.run(1.0).state is State.HOME


# --- e-stop ---------------------------------------------------------------------------------


@pytest.mark.parametrize("state", [State.IDLE, State.CONFIRMING, State.EXECUTING, State.HOME])
def test_failsafe_reaches_estop_from_every_state_in_one_tick(state: State) -> None:
    d = started()
    if state is State.CONFIRMING:
        d.hand = pointing()
        d.tick()
    elif state is State.EXECUTING:
        d = executing()
    elif state is State.HOME:
        d = homing(Pose2D(), Pose2D(1.0, 0.0, 0.0))
    assert d.state is state
    d.faults = {Fault.BUS_ERROR}
    d.tick()
    assert last_transition(d) == (state.value, "estop", "bus_error")


def test_reset_accepted_lands_in_idle_without_motion() -> None:
    d = executing()
    d.faults = {Fault.CAMERA_STALL}
    d.tick()
    d.faults = set()
    result = d.reset()
    assert (result.state, result.command.action, last_transition(d)) == (
        State.IDLE, CommandAction.STOP, ("estop", "idle", "reset"))


def test_reset_refused_while_a_fault_is_active_names_it() -> None:
    d = executing()
    d.faults = {Fault.DRIVE_FAULT}
    d.tick()
    d.reset()
    assert d.kinds("reset")[-1] == {"t": pytest.approx(d.t - 2 * DT), "kind": "reset", "source": "request",
                                   "accepted": False, "reason": "active: drive_fault"}


def test_reset_refused_while_a_person_is_in_the_zone() -> None:
    d = executing()
    d.person(0.8)
    d.tick()
    assert d.reset().state is State.ESTOP


def test_a_held_reset_request_is_one_request() -> None:
    d = executing()
    d.faults = {Fault.BUS_ERROR}
    d.tick()
    d.tick(reset=True)  # refused: fault active
    d.faults = set()
    assert d.tick(reset=True).state is State.ESTOP  # still the same (held) request


def test_the_gesture_held_across_a_reset_does_not_restart_motion() -> None:
    d = executing()
    d.faults = {Fault.BUS_ERROR}
    d.tick()
    d.faults = set()
    d.reset()
    assert d.run(5.0).state is State.IDLE  # pointing held the whole time


def test_reset_gesture_held_for_its_hold_time_resets() -> None:
    d = executing()
    d.faults = {Fault.BUS_ERROR}
    d.tick()
    d.faults = set()
    d.hand = hand(Gesture.THUMBS_UP)
    d.run(d.config.gestures.thumbs_up.hold_s - DT)
    assert d.state is State.ESTOP
    d.run(2 * DT)
    assert (d.state, d.kinds("reset")[-1]["source"]) == (State.IDLE, "gesture")


def test_reset_gesture_requests_once_per_hold() -> None:
    d = started()
    d.faults = {Fault.BUS_ERROR}
    d.tick()
    d.hand = hand(Gesture.THUMBS_UP)
    d.run(2.5)  # refused once: fault active
    d.faults = set()
    d.run(3.0)  # still the same hold: no new request
    assert (d.state, len(d.kinds("reset"))) == (State.ESTOP, 2)  # the boot reset + the refused one


def test_reset_outside_estop_is_reported_and_ignored() -> None:
    d = started()
    d.reset()
    assert (d.state, d.kinds("reset")[-1]["reason"]) == (State.IDLE, "not latched")


# --- live reconfiguration ---------------------------------------------------------------------


def test_reconfigure_keeps_the_latch() -> None:
    d = Driver()
    d.tick()
    d.core.reconfigure(make_config({"control": {"max_duration_s": 5.0}}))
    assert (d.tick().state, d.core.latched_causes, d.core.config.control.max_duration_s) == (
        State.ESTOP, ("startup",), 5.0)


def test_reconfigure_is_refused_while_moving() -> None:
    d = executing()
    with pytest.raises(RuntimeError, match="while executing"):
        d.core.reconfigure(make_config())


def test_reconfigure_in_idle_applies_the_new_map_without_restarting_a_held_gesture() -> None:
    d = executing(config=make_config({"control": {"max_duration_s": 2.0}}))
    d.run(2.0)
    assert d.state is State.IDLE  # max duration; pointing still held
    d.core.reconfigure(make_config({"gestures": {"pointing": {"hold_s": 0.1}}}))
    assert d.run(2.0).state is State.IDLE  # the old hold still has to be released


def test_a_gesture_held_across_a_stop_is_ignored_once_with_the_reason() -> None:
    # the release-first rule: a fist shown while the robot drives ends the drive (hand lost) but
    # does not home until the hand is lowered; the journal and the log say so once
    d = executing()
    d.hand = hand(Gesture.FIST)
    d.run(3.0)
    assert d.state is State.IDLE and last_transition(d) == ("executing", "idle", "hand_lost")
    ignored = d.kinds("gesture_ignored")
    assert len(ignored) == 1 and ignored[0]["gesture"] == "fist"
    assert "lower your hand first" in str(ignored[0]["reason"])
    d.hand = None
    d.tick()
    d.hand = hand(Gesture.FIST)
    d.tick()
    assert d.state is State.CONFIRMING  # lowered and shown again: it counts
