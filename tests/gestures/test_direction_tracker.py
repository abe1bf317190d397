"""DirectionTracker: 8 pointing sectors with hysteresis at the borders (pure, no models needed)."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from supervisor.gestures.direction import DirectionTracker, angular_distance_deg
from supervisor.vocabulary import Direction


def test_first_angle_gives_its_plain_sector() -> None:
    tracker = DirectionTracker(hysteresis_deg=8.0)
    assert tracker.current is None
    assert tracker.update(93.0) is Direction.N
    assert tracker.current is Direction.N


def test_crossing_a_border_by_less_than_the_hysteresis_keeps_the_sector() -> None:
    tracker = DirectionTracker(hysteresis_deg=8.0)
    tracker.update(90.0)  # N: 67.5 .. 112.5
    assert tracker.update(112.6) is Direction.N  # just past the N/NW border
    assert tracker.update(120.4) is Direction.N  # 22.5 + 8 = 30.5 from N's centre, still inside
    assert tracker.update(67.5 - 7.9) is Direction.N


def test_crossing_a_border_by_more_than_the_hysteresis_switches() -> None:
    tracker = DirectionTracker(hysteresis_deg=8.0)
    tracker.update(90.0)
    assert tracker.update(121.0) is Direction.NW
    # and back: NW is now sticky the same way
    assert tracker.update(110.0) is Direction.NW
    assert tracker.update(104.0) is Direction.N


def test_jitter_on_a_border_does_not_flicker() -> None:
    tracker = DirectionTracker(hysteresis_deg=8.0)
    seen = [tracker.update(22.5 + d) for d in (-1.0, 1.0, -2.0, 2.5, -0.5, 3.0, -3.0)]
    assert set(seen) == {Direction.E}
    plain = {Direction.from_angle(22.5 + d) for d in (-1.0, 1.0)}
    assert plain == {Direction.E, Direction.NE}  # without hysteresis it would flicker


def test_wraps_around_zero() -> None:
    tracker = DirectionTracker(hysteresis_deg=8.0)
    assert tracker.update(359.0) is Direction.E
    assert tracker.update(-25.0) is Direction.E  # 335°, 25° from E's centre
    assert tracker.update(25.0) is Direction.E
    assert tracker.update(-31.0) is Direction.SE
    assert tracker.update(700.0) is Direction.SE  # 340°: 25° from SE's centre (315°)


def test_far_jump_switches_at_once() -> None:
    tracker = DirectionTracker(hysteresis_deg=8.0)
    tracker.update(90.0)
    assert tracker.update(270.0) is Direction.S


def test_reset_forgets_the_sector() -> None:
    tracker = DirectionTracker(hysteresis_deg=8.0)
    tracker.update(90.0)
    assert tracker.update(118.0) is Direction.N
    tracker.reset()
    assert tracker.current is None
    assert tracker.update(118.0) is Direction.NW


@pytest.mark.parametrize("bad", [-0.1, 22.5, 40.0, math.nan])
def test_bad_hysteresis_is_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="hysteresis_deg"):
        DirectionTracker(hysteresis_deg=bad)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_angle_is_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="finite"):
        DirectionTracker().update(bad)


finite_angles = st.floats(-720.0, 720.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=300, deadline=None)
@given(angles=st.lists(finite_angles, min_size=1, max_size=50), hysteresis=st.floats(0.0, 22.4))
def test_reported_sector_is_never_far_from_the_angle(angles: list[float], hysteresis: float) -> None:
    tracker = DirectionTracker(hysteresis_deg=hysteresis)
    for angle in angles:
        sector = tracker.update(angle)
        assert angular_distance_deg(angle, sector.angle_deg) <= 22.5 + hysteresis + 1e-9


@settings(max_examples=300, deadline=None)
@given(angles=st.lists(finite_angles, min_size=1, max_size=50))
def test_zero_hysteresis_is_the_plain_sector(angles: list[float]) -> None:
    tracker = DirectionTracker(hysteresis_deg=0.0)
    for angle in angles:
        plain = Direction.from_angle(angle)
        got = tracker.update(angle)
        # Exactly on a border either neighbour is right; everywhere else they agree.
        on_border = abs(angular_distance_deg(angle, plain.angle_deg) - 22.5) < 1e-9
        assert got is plain or on_border


@settings(max_examples=300, deadline=None)
@given(centre=finite_angles, jitter=st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=40),
       hysteresis=st.floats(2.0, 20.0))
def test_jitter_within_the_hysteresis_never_changes_the_sector(
    centre: float, jitter: list[float], hysteresis: float
) -> None:
    tracker = DirectionTracker(hysteresis_deg=hysteresis)
    sectors = [tracker.update(centre + j * hysteresis / 2.0) for j in jitter]
    changes = sum(a is not b for a, b in itertools.pairwise(sectors))
    # Every later angle is within the hysteresis of the first, which lay inside its sector.
    assert changes == 0
