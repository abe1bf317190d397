#!/usr/bin/env python3
"""Measure the gesture classifier on the development set with the real MediaPipe HandLandmarker.

Usage::

    .venv/bin/python scripts/evaluate_gestures.py [--data DIR] [--hand-model PATH] [--json]
        [--no-rotation] [--cache DIR]

Every gesture image of ``MANIFEST.csv`` goes through the real HandLandmarker (IMAGE mode,
``num_hands=2``, default thresholds). The **operator hand** is the detected hand with the largest
landmark bounding box in pixels (the same rule the pipeline uses to pick an operator); only it is
classified. Scoring:

- a labelled gesture is correct only when a hand is found and classified as that gesture (an
  undetected hand counts as wrong);
- a ``negative`` image is correct when no hand is found or the hand is ``unknown``; any of the
  five gestures on it is a **false command**.

Rotation test: each dev ``pointing`` image (all point up, N) is rotated counter-clockwise by
0, 45, ..., 315 degrees on an expanded canvas (nothing is cut off) and detected again. Turning the
photo CCW by θ turns the finger to 90° + θ, so the expected sector is ``Direction.from_angle(90 +
θ)``. Counted over rotations in which a hand was detected; a hit needs ``pointing`` *and* the right
sector.

Exit status: 0 after printing, 2 on bad input (missing data, model or manifest).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import itertools
import json
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # run as a plain script from a checkout
    sys.path.insert(0, str(REPO))

from supervisor.config.perception import HandsConfig  # noqa: E402
from supervisor.errors import ModelError  # noqa: E402
from supervisor.gestures.classifier import GestureResult, classify_hand  # noqa: E402
from supervisor.gestures.landmarks import HandLandmarks  # noqa: E402
from supervisor.perception.frames import Frame  # noqa: E402
from supervisor.perception.landmarkers import HandLandmarkerEdge, RunMode  # noqa: E402
from supervisor.vocabulary import Direction, Gesture  # noqa: E402

NEGATIVE = "negative"
NO_HAND = "no_hand"
LABELS = (*(g.value for g in Gesture if g is not Gesture.UNKNOWN), NEGATIVE)
PREDICTIONS = (*(g.value for g in Gesture), NO_HAND)
COMMAND_GESTURES = frozenset(g.value for g in Gesture if g is not Gesture.UNKNOWN)
ROTATIONS_DEG = tuple(range(0, 360, 45))

Image = npt.NDArray[np.uint8]
Detector = Callable[[Image], list[HandLandmarks]]


class InputError(Exception):
    """Bad command-line input: a missing data folder, manifest, image or model."""


@dataclass(frozen=True, slots=True)
class Sample:
    """One gesture image of the manifest."""

    file: str  # relative to the data folder
    label: str  # a gesture value or "negative"
    direction: Direction | None  # pointing only


@dataclass(frozen=True, slots=True)
class Outcome:
    """What the pipeline made of one image."""

    sample: Sample
    predicted: str  # a Gesture value or "no_hand"
    result: GestureResult | None
    hands: int
    rotation_deg: int = 0
    hand: HandLandmarks | None = None  # the operator hand that was classified

    @property
    def correct(self) -> bool:
        if self.sample.label == NEGATIVE:
            return self.predicted in (Gesture.UNKNOWN.value, NO_HAND)
        return self.predicted == self.sample.label


@dataclass(slots=True)
class Report:
    """Accuracy figures over the dev set."""

    outcomes: list[Outcome]
    confusion: dict[str, dict[str, int]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.confusion = {label: dict.fromkeys(PREDICTIONS, 0) for label in LABELS}
        for outcome in self.outcomes:
            self.confusion[outcome.sample.label][outcome.predicted] += 1

    @property
    def accuracy(self) -> float:
        return sum(o.correct for o in self.outcomes) / max(1, len(self.outcomes))

    @property
    def negatives(self) -> list[Outcome]:
        return [o for o in self.outcomes if o.sample.label == NEGATIVE]

    @property
    def false_command_rate(self) -> float:
        negatives = self.negatives
        false = sum(o.predicted in COMMAND_GESTURES for o in negatives)
        return false / max(1, len(negatives))

    def as_dict(self) -> dict[str, object]:
        return {
            "images": len(self.outcomes),
            "accuracy": round(self.accuracy, 4),
            "false_command_rate": round(self.false_command_rate, 4),
            "negatives": len(self.negatives),
            "confusion": self.confusion,
            "errors": [
                {"file": o.sample.file, "label": o.sample.label, "predicted": o.predicted}
                for o in self.outcomes
                if not o.correct
            ],
        }


@dataclass(slots=True)
class RotationReport:
    """Pointing sector hits over rotated copies of the dev pointing images."""

    outcomes: list[Outcome]

    @staticmethod
    def expected(outcome: Outcome) -> Direction:
        base = outcome.sample.direction or Direction.N
        return Direction.from_angle(base.angle_deg + outcome.rotation_deg)

    def hit(self, outcome: Outcome) -> bool:
        result = outcome.result
        return (
            result is not None
            and result.gesture is Gesture.POINTING
            and result.direction is self.expected(outcome)
        )

    @property
    def detected(self) -> list[Outcome]:
        return [o for o in self.outcomes if o.result is not None]

    @property
    def sector_rate(self) -> float:
        detected = self.detected
        return sum(self.hit(o) for o in detected) / max(1, len(detected))

    def per_rotation(self) -> dict[int, tuple[int, int, int]]:
        """rotation → (images, detected, hits)."""
        table: dict[int, tuple[int, int, int]] = {}
        for rotation in sorted({o.rotation_deg for o in self.outcomes}):
            rows = [o for o in self.outcomes if o.rotation_deg == rotation]
            found = [o for o in rows if o.result is not None]
            table[rotation] = (len(rows), len(found), sum(self.hit(o) for o in found))
        return table

    def as_dict(self) -> dict[str, object]:
        return {
            "images": len(self.outcomes),
            "detected": len(self.detected),
            "sector_rate": round(self.sector_rate, 4),
            "per_rotation": {
                str(r): {"images": n, "detected": d, "hits": h}
                for r, (n, d, h) in self.per_rotation().items()
            },
            "misses": [
                {
                    "file": o.sample.file,
                    "rotation_deg": o.rotation_deg,
                    "expected": self.expected(o).value,
                    "gesture": o.result.gesture.value if o.result else None,
                    "direction": o.result.direction.value
                    if o.result and o.result.direction
                    else None,
                    "angle_deg": round(o.result.angle_deg, 1)
                    if o.result and o.result.angle_deg is not None
                    else None,
                }
                for o in self.detected
                if not self.hit(o)
            ],
        }


# --- data -------------------------------------------------------------------------------------


def load_samples(data_dir: Path) -> list[Sample]:
    """The gesture rows of ``MANIFEST.csv``.

    Raises:
        InputError: when the manifest is missing or a row has an unknown label or direction.
    """
    manifest = data_dir / "MANIFEST.csv"
    if not manifest.is_file():
        raise InputError(f"{manifest}: not found (pass --data DIR with a MANIFEST.csv)")
    samples = []
    with manifest.open(newline="", encoding="utf-8") as handle:
        for line, row in enumerate(csv.DictReader(handle), start=2):
            if not row["file"].startswith("gestures/"):
                continue
            if row["label"] not in LABELS:
                raise InputError(f"{manifest}:{line}: label: unknown label {row['label']!r}")
            direction = _manifest_direction(row.get("direction") or "", manifest, line)
            samples.append(Sample(row["file"], row["label"], direction))
    if not samples:
        raise InputError(f"{manifest}: no gesture rows")
    return samples


_MANIFEST_DIRECTIONS = {"up": Direction.N, "down": Direction.S, "left": Direction.W,
                        "right": Direction.E}


def _manifest_direction(text: str, manifest: Path, line: int) -> Direction | None:
    if not text:
        return None
    if text in _MANIFEST_DIRECTIONS:
        return _MANIFEST_DIRECTIONS[text]
    try:
        return Direction(text.upper())
    except ValueError:
        raise InputError(f"{manifest}:{line}: direction: unknown direction {text!r}") from None


def read_image(path: Path) -> Image:
    """Read an image as BGR.

    Raises:
        InputError: when the file is missing or cannot be decoded.
    """
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise InputError(f"{path}: cannot read image")
    return np.asarray(image, dtype=np.uint8)


def rotate_expanded(image: Image, angle_deg: float) -> Image:
    """Rotate ``image`` counter-clockwise by ``angle_deg`` on a canvas large enough to keep it all."""
    if angle_deg % 360 == 0:
        return image
    height, width = image.shape[:2]
    matrix = cv2.getRotationMatrix2D((width / 2.0, height / 2.0), angle_deg, 1.0)
    cos, sin = abs(matrix[0, 0]), abs(matrix[0, 1])
    new_w = int(np.ceil(height * sin + width * cos))
    new_h = int(np.ceil(height * cos + width * sin))
    matrix[0, 2] += new_w / 2.0 - width / 2.0
    matrix[1, 2] += new_h / 2.0 - height / 2.0
    rotated = cv2.warpAffine(image, matrix, (new_w, new_h), flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
    return np.asarray(rotated, dtype=np.uint8)


# --- detection --------------------------------------------------------------------------------


def open_detector(model_path: Path) -> tuple[Detector, Callable[[], None]]:
    """The project's HandLandmarker edge (IMAGE mode, two hands, default thresholds) and its close.

    It is the same edge ``gesture-supervisor detect`` uses, so the real pipeline is measured.

    Raises:
        InputError: when the model file is missing or MediaPipe cannot load it.
    """
    if not model_path.is_file():
        raise InputError(f"{model_path}: hand model not found (pass --hand-model PATH or set "
                         "GESTURE_SUPERVISOR_HAND_MODEL)")
    try:
        edge = HandLandmarkerEdge(model_path, HandsConfig(), RunMode.IMAGE)
    except ModelError as error:
        raise InputError(str(error)) from None
    frames = itertools.count()

    def detect(image_bgr: Image) -> list[HandLandmarks]:
        return list(edge.detect(Frame(image_bgr, 0.0, next(frames))))

    return detect, edge.close


def operator_hand(hands: Sequence[HandLandmarks]) -> HandLandmarks | None:
    """The operator rule: the hand with the largest landmark bounding box in pixels."""
    return max(hands, key=lambda h: h.area_px(), default=None)


class LandmarkCache:
    """Detections on disk, keyed by image file, rotation and model, so iterating is fast."""

    def __init__(self, folder: Path | None, model_path: Path) -> None:
        self._folder = folder
        self._model = f"{model_path.resolve()}:{model_path.stat().st_size}"
        if folder is not None:
            folder.mkdir(parents=True, exist_ok=True)

    def _path(self, image: Path, rotation: int) -> Path | None:
        if self._folder is None:
            return None
        stat = image.stat()
        key = f"{self._model}|{image.resolve()}|{stat.st_size}|{stat.st_mtime_ns}|{rotation}"
        return self._folder / (hashlib.sha256(key.encode()).hexdigest()[:24] + ".npz")

    def get(self, image: Path, rotation: int) -> list[HandLandmarks] | None:
        path = self._path(image, rotation)
        if path is None or not path.exists():
            return None
        with np.load(path) as data:
            return [
                HandLandmarks(data["image"][i], data["world"][i], str(data["handedness"][i]),
                              float(data["score"][i]), int(data["size"][0]), int(data["size"][1]))
                for i in range(len(data["score"]))
            ]

    def put(self, image: Path, rotation: int, hands: list[HandLandmarks], size: tuple[int, int]
            ) -> None:
        path = self._path(image, rotation)
        if path is None:
            return
        np.savez(
            path,
            image=np.array([h.image for h in hands]).reshape(-1, 21, 3),
            world=np.array([h.world for h in hands]).reshape(-1, 21, 3),
            handedness=np.array([h.handedness for h in hands], dtype=str),
            score=np.array([h.handedness_score for h in hands], dtype=np.float64),
            size=np.array(size),
        )


def detect_samples(
    samples: Iterable[Sample],
    data_dir: Path,
    detector_factory: Callable[[], Detector],
    cache: LandmarkCache | None = None,
    rotations: Sequence[int] = (0,),
) -> list[tuple[Sample, int, list[HandLandmarks]]]:
    """Every detection of every sample at every rotation (from the cache when given and filled).

    Raises:
        InputError: when an image cannot be read or the landmarker fails on it.
    """
    detector: Detector | None = None
    found = []
    for sample in samples:
        path = data_dir / sample.file
        for rotation in rotations:
            hands = cache.get(path, rotation) if cache is not None else None
            if hands is None:
                if detector is None:
                    detector = detector_factory()
                image = rotate_expanded(read_image(path), rotation)
                try:
                    hands = detector(image)
                except ModelError as error:
                    raise InputError(f"{path}: hand landmarker failed: {error}") from None
                if cache is not None:
                    cache.put(path, rotation, hands, (image.shape[1], image.shape[0]))
            found.append((sample, rotation, hands))
    return found


def classify_detections(
    detections: Iterable[tuple[Sample, int, list[HandLandmarks]]],
) -> list[Outcome]:
    """Classify the operator hand of each detection."""
    outcomes = []
    for sample, rotation, hands in detections:
        hand = operator_hand(hands)
        result = classify_hand(hand) if hand is not None else None
        predicted = result.gesture.value if result is not None else NO_HAND
        outcomes.append(Outcome(sample, predicted, result, len(hands), rotation, hand))
    return outcomes


# --- output -----------------------------------------------------------------------------------


def format_confusion(report: Report) -> str:
    """The confusion matrix as a fixed-width table (rows: label, columns: prediction)."""
    width = max(len(p) for p in PREDICTIONS) + 1
    lines = ["label \\ predicted".ljust(18) + "".join(p.rjust(width) for p in PREDICTIONS)
             + "  correct"]
    for label in LABELS:
        row = report.confusion[label]
        rows = [o for o in report.outcomes if o.sample.label == label]
        correct = sum(o.correct for o in rows)
        lines.append(label.ljust(18) + "".join(str(row[p]).rjust(width) for p in PREDICTIONS)
                     + f"  {correct}/{len(rows)}")
    return "\n".join(lines)


def format_text(report: Report, rotation: RotationReport | None) -> str:
    """Human-readable summary."""
    negatives = report.negatives
    false = sum(o.predicted in COMMAND_GESTURES for o in negatives)
    correct = sum(o.correct for o in report.outcomes)
    parts = [
        format_confusion(report),
        "",
        f"accuracy:           {report.accuracy:.1%} ({correct}/{len(report.outcomes)}; "
        "an undetected hand counts as wrong)",
        f"false-command rate: {report.false_command_rate:.1%} ({false}/{len(negatives)} "
        "negative images classified as one of the five gestures)",
    ]
    errors = [o for o in report.outcomes if not o.correct]
    if errors:
        parts.append("errors:")
        parts.extend(f"  {o.sample.file}: {o.sample.label} -> {o.predicted}"
                     + (f" ({o.result.confidence:.2f})" if o.result else "") for o in errors)
    if rotation is not None:
        detected = rotation.detected
        hits = sum(rotation.hit(o) for o in detected)
        parts += ["", "pointing rotation (photo rotated CCW by θ, expected sector at 90°+θ):"]
        for angle, (n, d, h) in rotation.per_rotation().items():
            parts.append(f"  {angle:3d}°  detected {d:2d}/{n}  right sector {h:2d}/{d}")
        parts.append(f"  right sector in {rotation.sector_rate:.1%} of detected cases "
                     f"({hits}/{len(detected)})")
    return "\n".join(parts)


def _default_data() -> Path:
    return Path(os.environ.get("GESTURE_SUPERVISOR_DATA", REPO.parent / "shared" / "data"))


def _default_model() -> Path:
    return Path(os.environ.get("GESTURE_SUPERVISOR_HAND_MODEL",
                               REPO.parent / "shared" / "models" / "hand_landmarker.task"))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=_default_data(),
                        help="data folder with MANIFEST.csv (default: $GESTURE_SUPERVISOR_DATA "
                             "or ../shared/data)")
    parser.add_argument("--hand-model", type=Path, default=_default_model(),
                        help="hand_landmarker.task (default: $GESTURE_SUPERVISOR_HAND_MODEL or "
                             "../shared/models/hand_landmarker.task)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--no-rotation", action="store_true", help="skip the rotation test")
    parser.add_argument("--cache", type=Path, default=None,
                        help="keep detections in this folder between runs (e.g. /tmp/gesture-cache)")
    args = parser.parse_args(argv)
    try:
        samples = load_samples(args.data)
        if not args.hand_model.is_file():
            raise InputError(f"{args.hand_model}: hand model not found (pass --hand-model PATH "
                             "or set GESTURE_SUPERVISOR_HAND_MODEL)")
        cache = LandmarkCache(args.cache, args.hand_model)
        closers: list[Callable[[], None]] = []

        def factory() -> Detector:
            detect, close = open_detector(args.hand_model)
            closers.append(close)
            return detect

        try:
            report = Report(classify_detections(detect_samples(samples, args.data, factory, cache)))
            rotation = None
            if not args.no_rotation:
                pointing = [s for s in samples if s.label == Gesture.POINTING.value]
                rotation = RotationReport(classify_detections(
                    detect_samples(pointing, args.data, factory, cache, ROTATIONS_DEG)))
        finally:
            for close in closers:
                close()
    except InputError as error:
        print(f"evaluate_gestures: {error}", file=sys.stderr)
        return 2
    if args.json:
        out: dict[str, object] = {"dev": report.as_dict()}
        if rotation is not None:
            out["rotation"] = rotation.as_dict()
        print(json.dumps(out, indent=2))
    else:
        print(format_text(report, rotation))
    return 0


if __name__ == "__main__":
    sys.exit(main())
