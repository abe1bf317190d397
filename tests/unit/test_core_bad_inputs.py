"""Inputs that are not numbers, or a clock that misbehaves, never lead to motion."""

from __future__ import annotations

import math

from core_support import DT, Driver, executing, make_config, pointing, started

from supervisor.vocabulary import (
    CommandAction,
    Gesture,
    HandEvidence,
    PersonEvidence,
    Pose2D,
    State,
    TickInputs,
)

NAN = float("nan")


def test_nan_confidence_is_no_gesture() -> None:
    d = started()
    d.hand = pointing(confidence=NAN)
    assert d.run(3.0).state is State.IDLE


def test_nan_distance_counts_as_inside_the_zone() -> None:
    d = executing()
    d.persons = (PersonEvidence(NAN),)
    assert d.tick().command.cause == "person_in_protective_zone"


def test_infinite_distance_counts_as_inside_the_zone() -> None:
    d = executing()
    d.persons = (PersonEvidence(math.inf),)
    assert d.tick().state is State.ESTOP


def test_nan_uncertainty_counts_as_inside_the_zone() -> None:
    d = executing()
    d.persons = (PersonEvidence(5.0, uncertainty_m=NAN),)
    assert d.tick().state is State.ESTOP


def test_nan_odometry_stops_homing() -> None:
    d = Driver()
    d.reset()
    d.odometry = Pose2D(1.0, 0.0, 0.0)
    d.hand = HandEvidence(Gesture.FIST, 0.95)
    d.run(1.1)
    assert d.state is State.HOME
    d.odometry = Pose2D(NAN, 0.0, 0.0)
    d.tick()
    assert d.kinds("transition")[-1]["cause"] == "odometry_missing"


def test_nan_clock_is_stale_evidence() -> None:
    d = executing()
    result = d.core.step(TickInputs(evidence_t=d.t, hand=pointing()), NAN)
    assert (result.state, result.command.action) == (State.ESTOP, CommandAction.ESTOP)


def test_a_clock_going_backwards_does_not_extend_max_duration() -> None:
    d = executing(config=make_config({"control": {"max_duration_s": 2.0}}))
    d.run(1.0)
    d.t -= 0.5  # the clock jumps back; the core keeps its own time from running backwards
    d.run(1.2)
    assert d.state is State.IDLE


def test_nan_evidence_time_is_stale() -> None:
    d = started()
    d.fresh, d.evidence_t = False, NAN
    assert d.tick().command.cause == "stale_evidence"


def test_nan_clock_on_the_first_tick() -> None:
    d = Driver()
    result = d.core.step(TickInputs(evidence_t=0.0), NAN)
    assert (result.state, result.events[0].t) == (State.ESTOP, 0.0)


def test_every_tick_after_a_bad_input_is_still_decided() -> None:
    d = executing()
    d.persons = (PersonEvidence(NAN),)
    d.run(10 * DT)
    d.persons = ()
    assert d.run(1.0).command.is_motion is False
