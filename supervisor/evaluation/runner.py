"""Run labelled photos through the real perception pipeline and classify what it saw.

Detection (MediaPipe: hands, pose, the second look) is the expensive part and does not depend on
the classifier's thresholds, so it is kept apart: :func:`look_at_photos` turns each photo (and
each rotated copy of a pointing photo) into a :class:`Sighting` through
:meth:`PerceptionPipeline.observe`, the same call ``detect`` makes; :func:`classify` turns
sightings into scored outcomes with any :class:`ClassifierParams`, which is what the
leave-one-source-out fit needs. ``--cache DIR`` keeps sightings between runs
(:mod:`supervisor.evaluation.sighting_cache`).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import cv2
import numpy as np
import numpy.typing as npt

from supervisor.evaluation.manifest import load_manifest
from supervisor.evaluation.scoring import NO_HAND, Outcome, Sample
from supervisor.evaluation.sighting import LOOK_ORDER, Sighting
from supervisor.evaluation.sighting_cache import SightingCache
from supervisor.gestures.classifier import (
    DEFAULT_PARAMS,
    ClassifierParams,
    GestureResult,
    classify_features,
    measure_hand,
)
from supervisor.gestures.contact import touches_another_hand
from supervisor.gestures.face import touches_face
from supervisor.gestures.features import HandFeatures
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.gestures.reread import agreed
from supervisor.gestures.shape_check import ShapeCheck
from supervisor.gestures.shape_check_weights import SHIPPED_CHECKS
from supervisor.perception.faces import face_zones
from supervisor.perception.frames import Frame, read_image
from supervisor.perception.pipeline import PerceptionPipeline
from supervisor.perception.second_look import SecondLookParams, crops_needed
from supervisor.vocabulary import Gesture

Image = npt.NDArray[np.uint8]
ROTATIONS_DEG = tuple(range(0, 360, 45))


def rotate_expanded(image: Image, angle_deg: float) -> Image:
    """Rotate ``image`` counter-clockwise by ``angle_deg`` on a canvas that keeps all of it."""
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


def every_view(manifests: Sequence[Path]) -> Iterator[tuple[Sample, int, Image]]:
    """Every photo of ``manifests`` as ``(sample, rotation, image)``, each pointing photo also
    rotated by every angle of :data:`ROTATIONS_DEG` (the measurement scripts' walk).

    Raises:
        ManifestError: a manifest cannot be read; SourceError: a photo cannot be read.
    """
    for manifest in manifests:
        for sample in load_manifest(manifest):
            image = read_image(manifest.parent / sample.file)
            for rotation in ROTATIONS_DEG if sample.label == Gesture.POINTING.value else (0,):
                yield sample, rotation, rotate_expanded(image, rotation)


class Progress:
    """A one-line progress bar on a terminal; a line every 10 % otherwise (CI logs)."""

    def __init__(self, total: int, stream: TextIO | None = None, width: int = 30) -> None:
        self._total = max(1, total)
        self._stream = stream if stream is not None else sys.stderr
        self._tty = self._stream.isatty()
        self._width = width
        self._done = 0
        self._last_decile = -1

    def step(self, label: str = "") -> None:
        self._done += 1
        fraction = self._done / self._total
        if self._tty:
            filled = int(fraction * self._width)
            bar = "#" * filled + "." * (self._width - filled)
            self._stream.write(f"\r[{bar}] {self._done}/{self._total} {label[-40:]:40}")
            if self._done >= self._total:
                self._stream.write("\n")
        elif (decile := int(fraction * 10)) != self._last_decile:
            self._last_decile = decile
            self._stream.write(f"evaluate: {self._done}/{self._total} photos\n")
        self._stream.flush()


def look_at_photos(
    samples: Sequence[tuple[Sample, Path]],
    pipeline_factory: Callable[[], PerceptionPipeline],
    *,
    rotate_pointing: bool = False,
    cache: SightingCache | None = None,
    progress: Progress | None = None,
    close: bool = True,
) -> list[Sighting]:
    """Every photo (``(sample, path)``) through the pipeline; pointing photos also rotated.

    The pipeline is created only if some photo is not in the cache, and closed at the end unless
    ``close`` is false (the caller owns it).

    Raises:
        ModelError: MediaPipe failed; SourceError: a photo cannot be read.
    """
    pipeline: PerceptionPipeline | None = None
    sightings = []
    try:
        for sample, path in samples:
            rotations = ROTATIONS_DEG if rotate_pointing and sample.label == Gesture.POINTING.value else (0,)
            image: Image | None = None
            for rotation in rotations:
                sighting = cache.get(path, rotation) if cache is not None else None
                if sighting is None or sighting.sample != sample:
                    if pipeline is None:
                        pipeline = pipeline_factory()
                    if image is None:
                        image = read_image(path)
                    sighting = look_at(pipeline, sample, rotate_expanded(image, rotation), rotation)
                    if cache is not None:
                        cache.put(path, sighting)
                sightings.append(sighting)
            if progress is not None:
                progress.step(sample.file)
    finally:
        if pipeline is not None and close:
            pipeline.close()
    return sightings


def look_at(pipeline: PerceptionPipeline, sample: Sample, image: Image, rotation: int = 0) -> Sighting:
    """What ``pipeline`` sees in one (already rotated) image."""
    result = pipeline.observe(Frame(image, 0.0, 0))
    hands = tuple(h.landmarks for h in result.hands)
    looks = tuple(h.look for h in result.hands)
    rereads = tuple(h.rereads for h in result.hands)
    order = sorted(range(len(hands)), key=lambda i: LOOK_ORDER.index(looks[i]))  # first-look hands first
    spent = result.timings_s.get("second_look", 0.0)
    poses = [p.pose for p in result.persons]
    first = tuple(h.landmarks for h in result.hands if h.look == "first")
    return Sighting(
        sample=sample,
        rotation_deg=rotation,
        hands=tuple(hands[i] for i in order),
        looks=tuple(looks[i] for i in order),
        rereads=tuple(rereads[i] for i in order) if any(rereads) else (),
        faces=face_zones(poses),
        first_look_hands=len(first),
        second_look_ran=pipeline.has_second_look and bool(crops_needed(first, poses, SecondLookParams())),
        second_look_s=spent,
        first_look_s=result.timings_s.get("hand", 0.0),
        zoom_out_ran="zoom_out" in result.timings_s,
        zoom_out_s=result.timings_s.get("zoom_out", 0.0),
        close_up_ran="close_up" in result.timings_s,
        close_up_s=result.timings_s.get("close_up", 0.0),
    )


@dataclass(frozen=True, slots=True)
class Case:
    """A sighting reduced to what the classifier's thresholds act on (features computed once)."""

    sample: Sample
    rotation_deg: int
    features: HandFeatures | None  # None: no hand, or a hand too small/degenerate to measure
    touching: bool  # a face or another hand
    detected: bool
    look: str | None
    rereads: tuple[tuple[HandFeatures | None, bool], ...] = ()  # each re-read's features, touching


def cases_of(sightings: Iterable[Sighting], params: ClassifierParams = DEFAULT_PARAMS) -> list[Case]:
    """Measure the operator hand of every sighting once."""
    cases = []
    for s in sightings:
        found = s.operator()
        if found is None:
            cases.append(Case(s.sample, s.rotation_deg, None, False, False, None))
            continue
        hand, look = found
        features = measure_hand(hand, params)
        rereads = tuple((measure_hand(r, params), _touching(r, s)) for r in s.operator_rereads())
        cases.append(Case(s.sample, s.rotation_deg, features, _touching(hand, s), True, look, rereads))
    return cases


def _touching(hand: HandLandmarks, s: Sighting) -> bool:
    return touches_face(hand, s.faces) or touches_another_hand(hand, s.hands)


def classify(cases: Iterable[Case], params: ClassifierParams = DEFAULT_PARAMS,
             checks: Sequence[ShapeCheck] = SHIPPED_CHECKS) -> list[Outcome]:
    """Score every case with ``params`` and ``checks`` (the same decision as ``classify_hand``)."""
    outcomes = []
    for c in cases:
        if not c.detected:
            outcomes.append(Outcome(c.sample, NO_HAND, rotation_deg=c.rotation_deg))
            continue
        if c.features is None:
            unknown = Gesture.UNKNOWN.value
            outcomes.append(Outcome(c.sample, unknown, rotation_deg=c.rotation_deg, look=c.look))
            continue
        result = classify_features(c.features, params, touching=c.touching, checks=checks)
        if result.gesture is Gesture.UNKNOWN and c.rereads:
            result = agreed(result, [
                GestureResult(Gesture.UNKNOWN, 0.0) if features is None
                else classify_features(features, params, touching=touching, checks=checks)
                for features, touching in c.rereads
            ])  # fmt: skip
        outcomes.append(Outcome(c.sample, result.gesture.value, result.direction, result.confidence,
                                c.rotation_deg, c.look))
    return outcomes
