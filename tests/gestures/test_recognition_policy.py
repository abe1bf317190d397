"""The safety-asymmetric policy over every development source, leave-one-source-out (the issue's figure).

All three development sets (27 sources). Each source is left out in turn: the classifier's fitted
borders are chosen, and its shape checks trained, on the other sources
(``supervisor.evaluation.loso``), the left-out source is scored with them, and the outcomes are
pooled. An undetected hand counts as wrong. The three rates are checked separately: missed stop
(the worst error), false motion (a negative read as pointing, fist or thumbs up), false stop.

Where the issue's targets are not reached (accuracy 96 %, every class 93 %), the tests hold the
measured level with a photo's margin, so a regression fails, and say so; docs/recognition.md
gives the causes (mostly landmark failures: an index read bent, the pinky read as the pointing
finger). The shipped borders are reproduced on the first two sets, where they were chosen.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import replace
from typing import Any

import pytest

from supervisor.evaluation.loso import (
    HeldOut,
    borders_of,
    classify_held_out,
    fit_borders,
    leave_one_source_out,
)
from supervisor.evaluation.runner import Case, cases_of, classify
from supervisor.evaluation.scoring import GESTURE_LABELS, LABELS, NEGATIVE, PREDICTIONS, Report, report
from supervisor.evaluation.shape_training import train_checks
from supervisor.evaluation.sighting import Sighting
from supervisor.gestures.classifier import DEFAULT_PARAMS
from supervisor.gestures.shape_check_weights import SHIPPED_CHECKS

pytestmark = [pytest.mark.models, pytest.mark.data]


@pytest.fixture(scope="module")
def cases(all_sightings: list[Sighting]) -> list[Case]:
    return cases_of(all_sightings)


@pytest.fixture(scope="module")
def all_upright(all_sightings: list[Sighting]) -> list[Sighting]:
    return [s for s in all_sightings if s.rotation_deg == 0]


@pytest.fixture(scope="module")
def held_out(cases: list[Case]) -> HeldOut:
    return leave_one_source_out(cases)


@pytest.fixture(scope="module")
def loso(held_out: HeldOut) -> Report:
    return report([o for o in held_out.outcomes if o.rotation_deg == 0],
                  [o for o in held_out.outcomes if o.sample.direction is not None])


def test_the_sets_are_the_documented_ones(all_upright: list[Sighting], upright: list[Sighting]) -> None:
    labels = Counter(s.sample.label for s in all_upright)
    assert sum(labels.values()) == 262 + 237 + 269, labels
    assert labels[NEGATIVE] == 46 + 61 + 83, labels
    assert len({s.sample.source for s in all_upright}) == 27
    assert len({s.sample.source for s in upright}) == 12


def test_shipped_borders_are_the_choice_on_the_first_two_sets(sightings: list[Sighting]) -> None:
    # The training command's result is what ships: refitting on the two sets it was chosen on
    # reproduces it (on all 27 sources the fit would tighten the stop border, which costs stops
    # at operator distance: docs/recognition.md).
    assert borders_of(fit_borders(cases_of(sightings))) == borders_of(DEFAULT_PARAMS)


def test_shipped_shape_checks_are_the_training_on_every_source(cases: list[Case]) -> None:
    # scripts/train_shape_checks.py wrote them; a fresh training on the same cases agrees (to
    # rounding of the optimiser) in every gesture's probability on every hand.
    fresh = train_checks(cases)
    assert [c.gesture for c in fresh] == [c.gesture for c in SHIPPED_CHECKS]
    for new, shipped in zip(fresh, SHIPPED_CHECKS, strict=True):
        for c in cases:
            if c.features is not None and c.rotation_deg == 0:
                numbers = c.features.numbers
                assert abs(new.probability(numbers) - shipped.probability(numbers)) < 1e-3, (
                    f"{c.sample.file}: the shipped checks are stale; run scripts/train_shape_checks.py")


def test_the_shape_checks_take_false_motion_away_held_out(cases: list[Case], loso: Report) -> None:
    # Measured: 7 false motions of 190 negatives without the checks (6 "O" hands and an OK sign
    # read as a fist), 1 with them; the checks cost no stop and at most two true fists or peaces.
    rules = report(o for o in leave_one_source_out(cases, with_checks=False).outcomes if o.rotation_deg == 0)
    assert loso.overall.false_motion <= rules.overall.false_motion - 4
    assert loso.overall.missed_stop == rules.overall.missed_stop
    assert loso.overall.correct >= rules.overall.correct + 8


def test_the_rereads_give_unknown_hands_their_gesture_held_out(cases: list[Case], loso: Report) -> None:
    # Measured: 715 of 768 right without the re-reads (each hand's first read alone), 724 with
    # them (5 pointing, 2 thumbs up, 2 peace, 1 fist; one negative more read as a stop); no
    # false motion and no missed stop added: only the agreement of both re-reads counts.
    first_reads = report(o for o in leave_one_source_out([replace(c, rereads=()) for c in cases]).outcomes
                         if o.rotation_deg == 0)  # fmt: skip
    assert sum(1 for c in cases if c.rereads) >= 700  # the still pipeline re-read the found hands
    assert loso.overall.correct >= first_reads.overall.correct + 7
    assert loso.overall.false_motion <= first_reads.overall.false_motion
    assert loso.overall.missed_stop <= first_reads.overall.missed_stop
    assert loso.overall.false_stop <= first_reads.overall.false_stop + 2


def test_missed_stop_at_most_1_percent_of_detected_stop_hands(loso: Report) -> None:
    r = loso.overall
    assert r.stop_detected >= 90
    assert r.missed_stop_of_detected <= 0.01, loso.as_dict()["worst"]


def test_missed_stop_at_most_3_percent_of_all_stop_photos(loso: Report) -> None:
    # Measured 1 of 168, a hand no look finds (a grey 128 px close-up; the close-up look found
    # the 8 others of its source, docs/recognition.md). Every missed stop is a hand not found.
    r = loso.overall
    assert r.missed_stop == r.missed_stop - r.missed_stop_detected
    assert r.missed_stop <= 0.03 * r.stop_photos, loso.as_dict()["worst"]


def test_false_motion_at_most_1_percent_of_negatives(loso: Report) -> None:
    r = loso.overall  # measured 1 of 190: a relaxed hand, far, read as pointing
    assert r.negatives == 190
    assert r.false_motion_rate <= 0.01, loso.as_dict()["worst"]


def test_false_stop_at_most_8_percent_of_negatives(loso: Report) -> None:
    assert loso.overall.false_stop_rate <= 0.08, loso.as_dict()["worst"]


def test_a_gesture_is_almost_never_read_as_another_motion_gesture(loso: Report) -> None:
    gesture_photos = sum(n for label, (_, n) in loso.overall.recall.items() if label != NEGATIVE)
    assert loso.overall.motion_confusions <= 0.01 * gesture_photos


def test_accuracy_on_found_hands(loso: Report) -> None:
    # Measured 94.9 % of found hands (700/738) and 94.3 % of all photos (724/768); the issue's
    # 96 % is not reached (docs/recognition.md: most misses are pointing hands the landmarker
    # reads with the index curled or another finger straight on every crop).
    # Held with a photo's margin. On the first two sets alone: 95.8 % (96.2 % before the checks,
    # which had next to no "O" hands there to learn from).
    found = [o for o in loso.errors if o.detected]
    detected = loso.overall.detected
    assert 1 - (len(found) - 1) / detected >= 0.948, [(o.sample.file, o.predicted) for o in found]
    assert loso.overall.correct >= 724 - 1


#: Held-out recall of found hands per class, measured (the issue asks 93 % of every class).
MEASURED_RECALL = {"open_palm": 1.0, "fist": 0.921, "pointing": 0.918, "thumbs_up": 0.935, "peace": 0.951,
                   "negative": 0.939}


@pytest.mark.parametrize("label", LABELS)
def test_every_class_recall_on_found_hands(held_out: HeldOut, label: str) -> None:
    rows = [o for o in held_out.outcomes if o.rotation_deg == 0 and o.sample.label == label and o.detected]
    right = sum(o.correct for o in rows)
    wrong = [(o.sample.file, o.predicted) for o in rows if not o.correct]
    assert (right + 1) / len(rows) >= MEASURED_RECALL[label], wrong


def test_every_source_has_its_own_three_rates(loso: Report, all_upright: list[Sighting]) -> None:
    assert set(loso.per_source) == {s.sample.source for s in all_upright}
    for source, rates in loso.per_source.items():
        as_dict = rates.as_dict()
        assert {"missed_stop", "false_motion", "false_stop", "recall", "confusion"} <= set(as_dict), source
    assert sum(r.photos for r in loso.per_source.values()) == loso.overall.photos


def test_confusion_matrix_accounts_for_every_photo(loso: Report) -> None:
    matrix = loso.overall.confusion
    assert set(matrix) == set(LABELS)
    assert all(set(row) == set(PREDICTIONS) for row in matrix.values())
    assert sum(sum(row.values()) for row in matrix.values()) == loso.overall.photos
    correct = sum(matrix[g][g] for g in GESTURE_LABELS)
    correct += matrix[NEGATIVE]["unknown"] + matrix[NEGATIVE]["no_hand"]
    assert correct == loso.overall.correct


def test_held_out_figure_is_no_better_than_the_in_sample_one(cases: list[Case], loso: Report) -> None:
    # Sanity of the protocol: scoring on the photos the borders were chosen on cannot lose.
    params = fit_borders(cases)
    in_sample = report(o for o in classify(cases, params, train_checks(cases, params)) if o.rotation_deg == 0)
    assert loso.overall.correct <= in_sample.overall.correct


def test_left_and_right_hands_both_recognised(operator_hands: Any) -> None:
    from supervisor.gestures.classifier import classify_hand

    hits: Counter[str] = Counter()
    for sample, hand in operator_hands:
        if sample.label != NEGATIVE and classify_hand(hand).gesture.value == sample.label:
            hits[hand.handedness] += 1
    assert hits["Left"] >= 40 and hits["Right"] >= 40, hits


def test_other_views_are_classified_held_out_as_the_photos(cases: list[Case], held_out: HeldOut) -> None:
    # evaluate --loso --distance classifies each photo's operator frames with its own fold's choice
    again = classify_held_out(cases, held_out)
    fold = {(o.sample.source, o.sample.file, o.rotation_deg): o.predicted for o in held_out.outcomes}
    assert [o.predicted for o in again] == [fold[(o.sample.source, o.sample.file, o.rotation_deg)]
                                            for o in again]
    assert any(a.predicted != b.predicted for a, b in zip(again, classify(cases), strict=True))
