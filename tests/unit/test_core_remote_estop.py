"""The remote e-stop (ROS 2 ``estop``) is a core input with its own failsafe row: latched, normal reset."""

from __future__ import annotations

from core_support import executing, started

from supervisor.core.rules import RULES_BY_NAME, ClearClass, Severity
from supervisor.vocabulary import CommandAction, State


def test_the_row_is_a_latched_estop_cleared_only_by_reset() -> None:
    rule = RULES_BY_NAME["remote_estop"]
    assert (rule.severity, rule.clear) == (Severity.ESTOP, ClearClass.ON_RESET)


def test_remote_estop_stops_motion_in_the_tick_it_arrives() -> None:
    d = executing()
    result = d.tick(remote_estop=True)
    assert (result.state, result.command.action, result.command.cause) == (
        State.ESTOP, CommandAction.ESTOP, "remote_estop")  # fmt: skip
    assert not result.command.is_motion
    fault = d.kinds("fault")[-1]
    assert (fault["cause"], fault["severity"]) == ("remote_estop", "estop")


def test_one_pulse_stays_latched_until_a_reset_and_the_reset_does_not_restart_motion() -> None:
    d = executing()
    d.tick(remote_estop=True)
    result = d.run(2.0)  # the pointing hand is still held
    assert (result.state, result.causes) == (State.ESTOP, ("remote_estop",))
    result = d.reset()
    assert result.state is State.IDLE
    result = d.run(2.0)
    assert result.state is State.IDLE  # the hand held since before the reset must be released first
    assert not result.command.is_motion


def test_a_reset_in_the_same_tick_as_a_remote_estop_is_refused() -> None:
    d = started()
    d.tick(remote_estop=True)
    result = d.tick(reset=True, remote_estop=True)
    assert result.state is State.ESTOP
    assert d.kinds("reset")[-1]["accepted"] is False
