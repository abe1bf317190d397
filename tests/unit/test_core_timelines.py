"""Timelines with scripted time (PX4 ``failsafe_test.cpp`` style): one assertion per step.

Each step sets inputs, advances the clock and checks one thing; the comment says what happens.
"""

from __future__ import annotations

from core_support import DT, Driver, hand, make_config, pointing

from supervisor.vocabulary import CommandAction, Direction, Fault, Gesture, Pose2D, State


def test_drive_estop_reset_home() -> None:
    d = Driver()
    # boot: latched, cause startup
    assert d.tick().command.cause == "startup"
    # operator reset: idle, still no motion
    assert d.reset().state is State.IDLE
    # point east: confirming, no motion yet
    d.hand = pointing(Direction.E)
    assert d.run(0.5).state is State.CONFIRMING
    # ... held past the hold time: executing, turning right
    assert d.run(0.6).command.angular < 0
    # the hand flickers away for 0.1 s: still executing (bridged)
    d.hand = None
    assert d.run(0.1).state is State.EXECUTING
    # back, now pointing north-west: same gesture, new twist
    d.hand = pointing(Direction.NW)
    assert d.tick().command.direction is Direction.NW
    # open palm: e-stop in the same tick
    d.hand = hand(Gesture.OPEN_PALM)
    assert d.tick().command.action is CommandAction.ESTOP
    # the palm goes away: still latched
    d.hand = None
    assert d.run(2.0).state is State.ESTOP
    # reset: idle, no motion
    assert d.reset().command.is_motion is False
    # fist held for its hold time: home
    d.odometry = Pose2D(0.5, 0.2, 1.0)
    d.hand = hand(Gesture.FIST)
    assert d.run(1.1).state is State.HOME


def test_fault_during_navigation_then_recovery() -> None:
    d = Driver()
    d.reset()
    d.hand = pointing(Direction.N)
    # executing after the hold
    assert d.run(1.1).state is State.EXECUTING
    # drive heartbeat lost: e-stop this tick
    d.faults = {Fault.DRIVE_HEARTBEAT_LOST}
    assert d.tick().command.cause == "drive_heartbeat_lost"
    # reset while the fault is active: refused
    d.tick(reset=True)
    assert d.kinds("reset")[-1]["accepted"] is False
    # heartbeats back: still latched (faults clear only on reset)
    d.faults = set()
    assert d.run(1.0).state is State.ESTOP
    # reset now: accepted, idle, and the pointing still held does not restart motion
    assert d.reset().state is State.IDLE
    # ... not even seconds later
    assert d.run(3.0).command.is_motion is False


def test_person_approaches_while_navigating() -> None:
    d = Driver()
    d.reset()
    d.person(6.0)
    d.hand = pointing(Direction.N)
    # navigating at full speed, person far away
    assert d.run(1.1).speed_scale == 1.0
    # person at 2.0 m (warning zone): slower
    d.person(2.0)
    slow = d.tick().command.linear
    assert 0 < slow < d.config.gestures.pointing.directions[Direction.N].linear  # type: ignore[union-attr]
    # person at 1.5 m: slower still
    d.person(1.5)
    assert d.tick().command.linear < slow
    # person at 1.1 m (protective zone): stop, latched
    d.person(1.1)
    assert d.tick().command.cause == "person_in_protective_zone"
    # person leaves: still stopped (needs reset by default)
    d.person(None)
    d.person(5.0)
    assert d.run(3.0).state is State.ESTOP


def test_auto_clear_then_fresh_gesture_needed() -> None:
    d = Driver(make_config({"proximity": {"auto_clear_after_s": 1.0}}))
    d.reset()
    d.hand = pointing(Direction.N)
    d.run(1.1)
    # person steps inside: stop
    d.person(1.0)
    assert d.tick().state is State.ESTOP
    # person steps out: the latch waits for 1 s of empty zone
    d.person(4.0)
    assert d.run(0.5).state is State.ESTOP
    # after 1 s: idle by itself
    assert d.run(0.6).state is State.IDLE
    # the pointing held all along does not restart motion
    assert d.run(2.0).command.is_motion is False
    # released and shown again: confirming anew
    d.hand = None
    d.tick()
    d.hand = pointing(Direction.N)
    assert d.tick().state is State.CONFIRMING


def test_stale_evidence_mid_motion() -> None:
    d = Driver()
    d.reset()
    d.hand = pointing(Direction.E)
    d.run(1.1)
    # camera frames stop: evidence ages
    d.fresh = False
    # within the hand-lost timeout: still moving on the last evidence
    assert d.run(d.config.control.hand_lost_timeout_s - 2 * DT).command.is_motion is True
    # the old evidence no longer keeps it going: hand lost, stop
    assert d.run(4 * DT).state is State.IDLE
    # past the stale timeout: e-stop, stale_evidence
    assert d.run(0.3).command.cause == "stale_evidence"
