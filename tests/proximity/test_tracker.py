"""Per-person Kalman distance tracking: smoothing, identities, dropouts, asymmetric gating."""

from __future__ import annotations

import numpy as np
import pytest

from supervisor.config.proximity import TrackingConfig
from supervisor.proximity.distance import DistanceEstimate
from supervisor.proximity.tracker import DistanceTracker, PersonObservation

DT = 1.0 / 30.0


def obs(distance: float, x: float = 600.0, sigma_rel: float = 0.08) -> PersonObservation:
    height = 300.0
    est = DistanceEstimate(distance, sigma_rel * distance, ())
    return PersonObservation(est, (x, 100.0, height / 3.0, height))


def test_smoothing_beats_raw_on_an_approach() -> None:
    rng = np.random.default_rng(0)
    tracker = DistanceTracker()
    raw_err, smooth_err = [], []
    for i in range(150):
        truth = 5.0 - 0.8 * i * DT  # walking in at 0.8 m/s
        measured = truth * (1.0 + rng.normal(0.0, 0.08))
        (person,) = tracker.update((obs(measured),), i * DT)
        if i >= 30:
            raw_err.append(abs(measured - truth))
            smooth_err.append(abs(person.distance_m - truth))
    assert np.mean(smooth_err) < 0.5 * np.mean(raw_err)
    assert person.velocity_mps == pytest.approx(-0.8, abs=0.3)
    assert person.track_id == 1


def test_every_person_gets_a_stable_id_nearest_first() -> None:
    tracker = DistanceTracker()
    for i in range(20):
        people = tracker.update((obs(4.0, x=200.0), obs(2.0, x=900.0)), i * DT)
    assert [p.distance_m for p in people] == sorted(p.distance_m for p in people)
    assert {p.track_id for p in people} == {1, 2}
    near = people[0]
    assert near.distance_m == pytest.approx(2.0, rel=0.02) and near.bbox[0] == 900.0


def test_missed_frames_coast_then_the_track_is_dropped() -> None:
    cfg = TrackingConfig(max_coast_s=0.3)
    tracker = DistanceTracker(cfg)
    for i in range(10):
        tracker.update((obs(3.0),), i * DT)
    (coasting,) = tracker.update((), 10 * DT)
    assert coasting.coasting and coasting.track_id == 1
    sigma_seen = coasting.sigma_m
    (later,) = tracker.update((), 15 * DT)
    assert later.sigma_m > sigma_seen  # uncertainty grows while unseen
    assert tracker.update((), 9 * DT + 0.31) == ()
    (back,) = tracker.update((obs(3.0),), 9 * DT + 0.4)
    assert back.track_id == 2 and not back.coasting


def test_a_coasting_track_never_drifts_away() -> None:
    tracker = DistanceTracker()
    for i in range(30):
        tracker.update((obs(2.0 + 1.0 * i * DT),), i * DT)  # walking away at 1 m/s
    last = tracker.update((obs(2.0 + 1.0 * 30 * DT),), 30 * DT)[0].distance_m
    (coasting,) = tracker.update((), 40 * DT)
    assert coasting.distance_m <= last


def test_much_nearer_reading_is_believed_at_once() -> None:
    tracker = DistanceTracker()
    for i in range(30):
        tracker.update((obs(4.0),), i * DT)
    (person,) = tracker.update((obs(1.5),), 30 * DT)
    assert person.distance_m == pytest.approx(1.5)


def test_single_much_farther_reading_is_ignored_a_repeated_one_is_not() -> None:
    tracker = DistanceTracker()
    for i in range(30):
        tracker.update((obs(1.5),), i * DT)
    (person,) = tracker.update((obs(4.0),), 30 * DT)
    assert person.distance_m == pytest.approx(1.5, rel=0.05)
    (person,) = tracker.update((obs(4.0),), 31 * DT)
    assert person.distance_m == pytest.approx(4.0)


def test_a_far_jump_in_the_image_is_another_person() -> None:
    tracker = DistanceTracker()
    tracker.update((obs(3.0, x=100.0),), 0.0)
    people = tracker.update((obs(3.0, x=1100.0),), DT)
    assert sorted(p.track_id for p in people) == [1, 2]
    assert [p.coasting for p in people if p.track_id == 1] == [True]


def test_time_must_not_go_backwards() -> None:
    tracker = DistanceTracker()
    tracker.update((obs(3.0),), 1.0)
    with pytest.raises(ValueError, match="backwards"):
        tracker.update((obs(3.0),), 0.5)


def test_evidence_carries_distance_uncertainty_and_id() -> None:
    tracker = DistanceTracker()
    (person,) = tracker.update((obs(2.5),), 0.0)
    ev = person.evidence()
    assert (ev.distance_m, ev.track_id) == (2.5, 1)
    assert ev.uncertainty_m == pytest.approx(0.2)
