"""Accuracy on the development photographs with the real HandLandmarker (the issue's "Done when").

Scoring is the evaluation script's: an undetected hand on a gesture image is wrong; a negative
image is right when no hand is found or the hand is ``unknown``; a negative classified as one of
the five gestures is a false command.
"""

from __future__ import annotations

from collections import Counter
from types import ModuleType
from typing import Any

import pytest

from supervisor.vocabulary import Gesture

pytestmark = [pytest.mark.models, pytest.mark.data]

COMMANDS = {g.value for g in Gesture if g is not Gesture.UNKNOWN}


@pytest.fixture(scope="module")
def report(evaluation: ModuleType, dev_detections: Any) -> Any:
    return evaluation.Report(evaluation.classify_detections(dev_detections))


def test_dev_set_is_the_documented_one(report: Any) -> None:
    counts = Counter(o.sample.label for o in report.outcomes)
    assert sum(counts.values()) == 262, counts
    assert counts["negative"] == 46, counts


def test_overall_accuracy_at_least_95_percent(evaluation: ModuleType, report: Any) -> None:
    assert report.accuracy >= 0.95, "\n" + evaluation.format_text(report, None)


def test_false_command_rate_at_most_3_percent(evaluation: ModuleType, report: Any) -> None:
    assert report.false_command_rate <= 0.03, "\n" + evaluation.format_text(report, None)


@pytest.mark.parametrize("label", sorted(COMMANDS))
def test_every_gesture_is_recognised_on_detected_hands(report: Any, label: str) -> None:
    # Per class, on the images where MediaPipe found a hand: no class may be sacrificed for the
    # overall figure.
    rows = [o for o in report.outcomes if o.sample.label == label and o.result is not None]
    recall = sum(o.correct for o in rows) / len(rows)
    assert recall >= 0.9, [(o.sample.file, o.predicted) for o in rows if not o.correct]


def test_confusion_matrix_accounts_for_every_image(evaluation: ModuleType, report: Any) -> None:
    matrix = report.confusion
    assert set(matrix) == set(evaluation.LABELS)
    assert all(set(row) == set(evaluation.PREDICTIONS) for row in matrix.values())
    assert sum(sum(row.values()) for row in matrix.values()) == len(report.outcomes)
    correct = sum(matrix[g][g] for g in COMMANDS)
    correct += matrix["negative"]["unknown"] + matrix["negative"]["no_hand"]
    assert correct == sum(o.correct for o in report.outcomes)


def test_left_and_right_hands_both_recognised(report: Any) -> None:
    hits: Counter[str] = Counter()
    for o in report.outcomes:
        if o.result is not None and o.sample.label in COMMANDS and o.correct:
            hits[o.hand.handedness] += 1
    assert hits["Left"] >= 20 and hits["Right"] >= 20, hits
