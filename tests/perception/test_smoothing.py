"""Kalman smoothing, evidence filtering, track ids and the operator rule (pure, scripted time)."""

from __future__ import annotations

import numpy as np
import pytest

from supervisor.config.perception import EvidenceFilterConfig, LandmarkFilterConfig
from supervisor.smoothing.evidence_filter import EvidenceFilter
from supervisor.smoothing.landmark_filter import PointFilterBank
from supervisor.smoothing.tracking import CentroidTracker, OperatorSelector
from supervisor.vocabulary import Gesture

DT = 1.0 / 30.0
CFG = LandmarkFilterConfig()


def _bank(n: int = 4, dropout_s: float = 0.3) -> PointFilterBank:
    return PointFilterBank(
        n, accel_std=CFG.image_accel_std, measurement_std=CFG.image_measurement_std,
        gate_mahalanobis=CFG.gate_mahalanobis, max_consecutive_outliers=CFG.max_consecutive_outliers,
        dropout_s=dropout_s,
    )


def _path(t: float, n: int = 4) -> np.ndarray:
    """n points moving together at a constant 0.3 image widths per second."""
    base = np.linspace(0.2, 0.5, n)
    return np.stack([base + 0.3 * t, base * 0.5 + 0.1 * t, np.zeros(n)], axis=1)


def test_the_bank_is_filterpy_kalman_filter_per_point() -> None:
    # The bank steps all points at once; each must be exactly filterpy's filter, gating included.
    from filterpy.kalman import KalmanFilter

    from supervisor.smoothing.landmark_filter import _H, _process_noise, _transition

    rng = np.random.default_rng(3)
    bank = _bank(n=6)
    r = np.eye(3) * CFG.image_measurement_std**2
    p0 = np.diag([*np.diag(r), 1.0, 1.0, 1.0])
    refs = []
    gated = 0
    t = 0.0
    for k in range(60):
        dt = DT * (1.0 + 0.5 * rng.random())  # uneven frame times
        t += dt
        z = _path(t, n=6) + rng.normal(0.0, CFG.image_measurement_std, (6, 3))
        if k % 7 == 3:
            z[k % 6] += 0.2  # one landmark jumps: gated, then accepted after repeated jumps
        out = bank.update(z, t)
        if k == 0:
            for point in z:
                kf = KalmanFilter(dim_x=6, dim_z=3)
                kf.x, kf.P, kf.H, kf.R = np.concatenate([point, np.zeros(3)]), p0.copy(), _H, r
                refs.append([kf, 0])
            continue
        expected = np.empty((6, 3))
        for i, ref in enumerate(refs):
            kf = ref[0]
            kf.predict(F=_transition(dt), Q=_process_noise(dt, CFG.image_accel_std))
            y = z[i] - _H @ kf.x
            if np.sqrt(y @ np.linalg.solve(kf.P[:3, :3] + r, y)) > CFG.gate_mahalanobis:
                ref[1] += 1
                gated += 1
                if ref[1] > CFG.max_consecutive_outliers:
                    kf.x, kf.P, ref[1] = np.concatenate([z[i], np.zeros(3)]), p0.copy(), 0
            else:
                kf.update(z[i])
                ref[1] = 0
            expected[i] = kf.x[:3]
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)
    assert gated > 0  # the gate was exercised


def test_noise_is_reduced_on_a_constant_velocity_track() -> None:
    rng = np.random.default_rng(7)
    bank = _bank()
    raw_err, filtered_err = [], []
    for k in range(90):
        t = k * DT
        truth = _path(t)
        measured = truth + rng.normal(0.0, CFG.image_measurement_std, truth.shape)
        out = bank.update(measured, t)
        if k >= 15:  # after the filter has settled
            raw_err.append(np.abs(measured - truth)[:, :2].mean())
            filtered_err.append(np.abs(out - truth)[:, :2].mean())
    assert np.mean(filtered_err) < 0.8 * np.mean(raw_err)


def test_a_single_outlier_is_gated_and_the_track_continues() -> None:
    bank = _bank()
    for k in range(20):
        bank.update(_path(k * DT), k * DT)
    t = 20 * DT
    jumped = _path(t)
    jumped[1] += np.array([0.25, -0.2, 0.0])  # one landmark jumps a quarter image width for one frame
    out = bank.update(jumped, t)
    assert bank.last_rejected.tolist() == [False, True, False, False]
    assert np.abs(out[1] - _path(t)[1]).max() < 0.02  # the prediction stands
    out = bank.update(_path(t + DT), t + DT)
    assert not bank.last_rejected.any()
    assert np.abs(out - _path(t + DT)).max() < 0.02


def test_a_landmark_that_really_moved_is_accepted_after_consecutive_outliers() -> None:
    bank = _bank()
    for k in range(20):
        bank.update(_path(k * DT), k * DT)
    shift = np.zeros((4, 3))
    shift[2] = [0.3, 0.0, 0.0]  # one landmark (a quarter of them) stays far off
    frames = list(range(20, 21 + CFG.max_consecutive_outliers))
    results = []
    for k in frames:
        results.append(bank.update(_path(k * DT) + shift, k * DT))
        rejected = bank.last_rejected.tolist()
    assert rejected == [False, False, False, False]  # accepted on the last frame ...
    assert np.abs(results[0][2] - _path(frames[0] * DT)[2]).max() < 0.02  # ... gated before
    assert np.abs(results[-1] - (_path(frames[-1] * DT) + shift)).max() < 1e-9


def test_a_whole_hand_change_passes_at_once() -> None:
    # Most landmarks jump together (fist -> open palm, or a fast move): no gating delay.
    bank = _bank()
    for k in range(20):
        bank.update(_path(k * DT), k * DT)
    jumps = np.array([[0.3, 0.0, 0.0], [0.2, -0.1, 0.0], [0.0, 0.0, 0.0], [0.25, 0.1, 0.0]])
    changed = _path(20 * DT) + jumps
    assert np.array_equal(bank.update(changed, 20 * DT), changed)
    assert not bank.last_rejected.any()


def test_a_dropout_resets_the_filter_to_the_measurement() -> None:
    bank = _bank(dropout_s=0.3)
    for k in range(20):
        bank.update(_path(k * DT), k * DT)
    t = 19 * DT + 0.5  # half a second without the hand
    elsewhere = _path(t) + np.array([0.4, 0.2, 0.0])
    out = bank.update(elsewhere, t)
    assert np.array_equal(out, elsewhere)
    assert not bank.last_rejected.any()


def test_time_going_backwards_restarts_instead_of_extrapolating() -> None:
    bank = _bank()
    bank.update(_path(1.0), 1.0)
    z = _path(0.5)
    assert np.array_equal(bank.update(z, 0.5), z)


def test_wrong_shape_is_refused() -> None:
    with pytest.raises(ValueError, match=r"expected \(4, 3\)"):
        _bank().update(np.zeros((21, 3)), 0.0)


# --- evidence filter ---------------------------------------------------------------------------


def _feed(f: EvidenceFilter, seq: list[Gesture | None], conf: float = 0.9) -> list[Gesture | None]:
    return [f.update(g, conf, i * DT).gesture for i, g in enumerate(seq)]


def test_one_bad_frame_does_not_start_anything() -> None:
    f = EvidenceFilter(EvidenceFilterConfig())
    out = _feed(f, [None] * 5 + [Gesture.OPEN_PALM] + [None] * 10, conf=1.0)
    assert Gesture.OPEN_PALM not in out


def test_one_bad_frame_among_unknowns_does_not_start_anything() -> None:
    f = EvidenceFilter(EvidenceFilterConfig())
    out = _feed(f, [Gesture.UNKNOWN] * 5 + [Gesture.FIST] + [Gesture.UNKNOWN] * 10, conf=1.0)
    assert Gesture.FIST not in out


def test_consistent_evidence_is_reported_within_150_ms() -> None:
    f = EvidenceFilter(EvidenceFilterConfig())
    out = _feed(f, [Gesture.OPEN_PALM] * 6)
    first = out.index(Gesture.OPEN_PALM)
    assert first * DT <= 0.150
    assert first >= 1  # never on the very first frame


@pytest.mark.parametrize("bad", [None, Gesture.FIST, Gesture.UNKNOWN])
def test_one_bad_frame_does_not_stop_a_reported_gesture(bad: Gesture | None) -> None:
    f = EvidenceFilter(EvidenceFilterConfig())
    out = _feed(f, [Gesture.POINTING] * 15 + [bad] + [Gesture.POINTING] * 5)
    assert out[14:] == [Gesture.POINTING] * 7


def test_a_changed_gesture_takes_over_and_a_lost_hand_ends() -> None:
    f = EvidenceFilter(EvidenceFilterConfig())
    out = _feed(f, [Gesture.POINTING] * 15 + [Gesture.FIST] * 8 + [None] * 8)
    assert out[14] is Gesture.POINTING
    assert Gesture.FIST in out[15:23] and out[-1] is None


def test_low_confidence_never_reaches_the_enter_threshold() -> None:
    f = EvidenceFilter(EvidenceFilterConfig())
    out = _feed(f, [Gesture.PEACE] * 60, conf=0.5)
    assert Gesture.PEACE not in out


# --- tracking and the operator ----------------------------------------------------------------


def test_track_ids_follow_moving_hands_and_survive_order_changes() -> None:
    tracker = CentroidTracker(max_distance=0.2, dropout_s=0.3)
    a, b = (0.2, 0.5), (0.8, 0.5)
    first = tracker.update([a, b], 0.0)
    second = tracker.update([(0.83, 0.5), (0.23, 0.52)], DT)  # both moved, listed in the other order
    assert second == [first[1], first[0]]


def test_a_hand_back_after_a_dropout_gets_a_new_id() -> None:
    tracker = CentroidTracker(max_distance=0.2, dropout_s=0.3)
    (first,) = tracker.update([(0.5, 0.5)], 0.0)
    assert tracker.update([], 0.2) == [] and tracker.live_ids == (first,)
    (again,) = tracker.update([(0.5, 0.5)], 0.6)
    assert again != first and tracker.closed == (first,)


def test_operator_is_the_largest_hand_and_does_not_flicker() -> None:
    sel = OperatorSelector()
    assert sel.choose({1: 100.0, 2: 300.0}, [1, 2], hold=False) == 2
    assert sel.choose({1: 330.0, 2: 300.0}, [1, 2], hold=False) == 2  # within 80 %: kept
    assert sel.choose({1: 500.0, 2: 300.0}, [1, 2], hold=False) == 1  # clearly larger: switch
    assert sel.order({1: 500.0, 2: 300.0, 3: 900.0}, 1) == [1, 3, 2]


def test_operator_is_kept_while_executing_even_when_unseen() -> None:
    sel = OperatorSelector()
    assert sel.choose({1: 100.0}, [1], hold=False) == 1
    assert sel.choose({1: 100.0, 2: 900.0}, [1, 2], hold=True) == 1  # larger hand ignored
    assert sel.choose({2: 900.0}, [1, 2], hold=True) is None  # operator unseen: nobody else
    assert sel.choose({2: 900.0}, [2], hold=True) is None  # even after its track ended
    assert sel.choose({2: 900.0}, [2], hold=False) == 2  # idle again: the rule applies
