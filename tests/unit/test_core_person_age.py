"""Person distances carry the capture time of their own frame (``TickInputs.persons_t``).

When the pose cannot keep up with the hands, the persons of a tick come from an earlier frame.
An old distance is stale evidence, exactly like an old hand: never "nobody there".
"""

from __future__ import annotations

import math

import pytest
from core_support import executing

from supervisor.vocabulary import CommandAction, PersonEvidence, State, TickInputs


def test_no_persons_time_means_as_new_as_the_hands() -> None:
    d = executing()  # persons_t None: scenario and evidence-log sources
    result = d.core.step(TickInputs(evidence_t=d.t, hand=d.hand, odometry=d.odometry), d.t)
    assert result.state is State.EXECUTING and result.command.action is CommandAction.NAVIGATE


def test_recent_persons_from_an_earlier_frame_keep_the_motion() -> None:
    d = executing()
    inputs = TickInputs(evidence_t=d.t, hand=d.hand, persons_t=d.t - 0.1, odometry=d.odometry)
    assert d.core.step(inputs, d.t).state is State.EXECUTING


@pytest.mark.parametrize("age_s", [0.6, math.inf, math.nan])
def test_old_or_missing_person_evidence_is_stale_evidence(age_s: float) -> None:
    d = executing()  # evidence_stale_timeout_s is 0.5 s; NaN: a broken clock
    # nobody in the (old) persons: must not read as an empty scene
    inputs = TickInputs(evidence_t=d.t, hand=d.hand, persons=(), persons_t=d.t - age_s, odometry=d.odometry)
    result = d.core.step(inputs, d.t)
    assert (result.state, result.command.action) == (State.ESTOP, CommandAction.ESTOP)
    assert result.command.cause == "stale_evidence"


def test_an_old_person_inside_the_zone_still_counts_as_inside() -> None:
    d = executing()
    near = (PersonEvidence(distance_m=0.5),)
    inputs = TickInputs(evidence_t=d.t, hand=d.hand, persons=near, persons_t=d.t, odometry=d.odometry)
    assert d.core.step(inputs, d.t).state is State.ESTOP  # inside: stop (latched)
    later = d.t + 1.0
    inputs = TickInputs(evidence_t=later, hand=d.hand, persons=(), persons_t=d.t, odometry=d.odometry)
    result = d.core.step(inputs, later)
    assert result.state is State.ESTOP
    assert {"stale_evidence", "person_in_protective_zone"} <= set(result.causes)
