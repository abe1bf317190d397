"""What the ROS 2 topics carry, from tick values (pure: no DDS)."""

from __future__ import annotations

import json

from supervisor.core.zones import ZoneDistances
from supervisor.runtime.ros2_payloads import CommandAnnouncer, persons_json, state_json
from supervisor.vocabulary import (
    CommandAction,
    Direction,
    Event,
    Fault,
    MotionCommand,
    PersonEvidence,
    State,
    StepResult,
    TickInputs,
)


def _transition(source: str, dest: str, cause: str) -> Event:
    return Event(0.0, "transition", {"from": source, "to": dest, "cause": cause})


def _navigate(direction: str, linear: float = 0.3) -> Event:
    return Event(0.0, "command", {"action": "navigate", "direction": direction, "linear": linear})


def test_one_text_per_executed_command() -> None:
    a = CommandAnnouncer()
    start = _transition("confirming", "executing", "hold_elapsed")
    assert a.update([start, _navigate("N")]) == ["navigate N"]
    assert a.update([_navigate("N", 0.2)]) == []  # a slower twist (warning zone) is the same command
    assert a.update([_navigate("NE")]) == ["navigate NE"]
    assert a.update([_transition("executing", "idle", "hand_lost")]) == ["stop"]
    assert a.update([_transition("idle", "confirming", "gesture_seen")]) == []
    assert a.update([start, _navigate("NE")]) == ["navigate NE"]  # a new run announces itself again
    assert a.update([_transition("executing", "estop", "remote_estop")]) == ["estop"]
    assert a.update([_transition("estop", "idle", "auto_clear")]) == []  # a latch clearing by itself
    assert a.update([_transition("idle", "estop", "stale_evidence")]) == ["estop"]
    assert a.update([_transition("estop", "idle", "reset")]) == ["reset"]
    assert a.update([_transition("confirming", "home", "hold_elapsed")]) == ["home"]
    assert a.update([_transition("home", "idle", "home_reached")]) == ["stop"]


def test_state_carries_state_causes_command_and_faults() -> None:
    result = StepResult(State.ESTOP, MotionCommand(CommandAction.ESTOP, cause="remote_estop"),
                        causes=("remote_estop", "stale_evidence"), speed_scale=0.5)  # fmt: skip
    state = json.loads(state_json(result, TickInputs(faults=frozenset({Fault.CAMERA_STALL})), 12.5, 1e9))
    assert state["state"] == "estop"
    assert state["causes"] == ["remote_estop", "stale_evidence"]
    assert state["command"] == {"action": "estop", "direction": None, "linear": 0.0, "angular": 0.0,
                                "cause": "remote_estop"}  # fmt: skip
    assert (state["faults"], state["speed_scale"], state["t"]) == (["camera_stall"], 0.5, 12.5)
    moving = StepResult(State.EXECUTING, MotionCommand(CommandAction.NAVIGATE, 0.3, -0.0, Direction.NE))
    assert json.loads(state_json(moving, TickInputs(), 0.0, 0.0))["command"]["direction"] == "NE"


def test_persons_are_zoned_like_the_core_does() -> None:
    zones = ZoneDistances(protective_m=2.0, warning_m=3.0, min_speed_scale=0.2)
    inputs = TickInputs(evidence_t=1.0, persons=(
        PersonEvidence(2.3, 0.4, track_id=1),   # 1.9 m once one sigma closer: protective
        PersonEvidence(2.8, 0.1, track_id=2),   # warning
        PersonEvidence(5.0, 0.2, track_id=3),
        PersonEvidence(float("nan"), 0.0),      # cannot be placed: counts as close
    ))  # fmt: skip
    persons = json.loads(persons_json(inputs, zones, 1.02, 0.0))
    assert [p["zone"] for p in persons["persons"]] == ["protective", "warning", "clear", "protective"]
    assert persons["persons"][3]["distance_m"] is None
    assert (persons["protective_m"], persons["warning_m"]) == (2.0, 3.0)
