"""Shared, session-scoped MediaPipe work for the gesture tests.

One real HandLandmarker (the project's edge, IMAGE mode, two hands) serves the whole session, and
every dev image is detected once: the accuracy, rotation, invariance and unknown-shape tests all
read the same detections. The measurement code is ``scripts/evaluate_gestures.py`` itself
(imported from its file), so the tests check exactly what the script prints.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from supervisor.gestures.landmarks import HandLandmarks

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "evaluate_gestures.py"

Detections = list[tuple[Any, int, list[HandLandmarks]]]


def _load_script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("evaluate_gestures", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["evaluate_gestures"] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def evaluation() -> ModuleType:
    """``scripts/evaluate_gestures.py`` as a module."""
    return _load_script()


@pytest.fixture(scope="session")
def detector(hand_model_path: Path, evaluation: ModuleType) -> Iterator[Any]:
    """One real HandLandmarker for the session (closed at the end)."""
    detect, close = evaluation.open_detector(hand_model_path)
    try:
        yield detect
    finally:
        close()


def _detect(
    evaluation: ModuleType, data_dir: Path, detector: Any, samples: list[Any], rotations: tuple[int, ...]
) -> Detections:
    result: Detections = evaluation.detect_samples(
        samples, data_dir, lambda: detector, None, rotations  # no disk cache: detect for real
    )
    return result


@pytest.fixture(scope="session")
def samples(evaluation: ModuleType, data_dir: Path) -> list[Any]:
    """Every gesture row of MANIFEST.csv."""
    result: list[Any] = evaluation.load_samples(data_dir)
    return result


@pytest.fixture(scope="session")
def dev_detections(evaluation: ModuleType, data_dir: Path, detector: Any, samples: list[Any]) -> Detections:
    """Every dev gesture image, detected once (262 images)."""
    return _detect(evaluation, data_dir, detector, samples, (0,))


@pytest.fixture(scope="session")
def rotated_pointing(
    evaluation: ModuleType, data_dir: Path, detector: Any, samples: list[Any]
) -> Detections:
    """The dev pointing photos rotated CCW by 0, 45, ..., 315 degrees (49 x 8 detections)."""
    pointing = [s for s in samples if s.label == "pointing"]
    return _detect(evaluation, data_dir, detector, pointing, evaluation.ROTATIONS_DEG)


@pytest.fixture(scope="session")
def rotated_thumbs_up(
    evaluation: ModuleType, data_dir: Path, detector: Any, samples: list[Any]
) -> Detections:
    """The dev thumbs-up photos turned sideways (90, 270) and upside down (180)."""
    thumbs = [s for s in samples if s.label == "thumbs_up"]
    return _detect(evaluation, data_dir, detector, thumbs, (90, 180, 270))


@pytest.fixture(scope="session")
def operator_hands(evaluation: ModuleType, dev_detections: Detections) -> list[tuple[Any, HandLandmarks]]:
    """(sample, operator hand) of every dev image where a hand was found."""
    found = []
    for sample, _, hands in dev_detections:
        hand = evaluation.operator_hand(hands)
        if hand is not None:
            found.append((sample, hand))
    return found
