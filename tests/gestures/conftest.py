"""Shared, session-scoped MediaPipe work for the gesture tests.

One real perception pipeline (hand and pose landmarkers, the second look; IMAGE mode, as
``detect`` and ``evaluate`` run stills) looks once at every photo of the development sets
(``../shared/data`` and ``../shared/data-extra``; ``all_sightings`` adds ``../shared/data-extra-2``)
and at every pointing photo rotated in 45° steps; the policy, rotation, invariance and
hard-negative tests all read the same sightings.
The code measured is ``supervisor.evaluation`` itself, the code behind ``gesture-supervisor
evaluate``, so the tests check exactly what the command prints. About 1,100 frames: roughly a
minute and a half on an idle 2-core machine (the third set another minute).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from supervisor.config.perception import PerceptionConfig
from supervisor.config.proximity import ProximityConfig
from supervisor.evaluation.manifest import load_manifest
from supervisor.evaluation.runner import look_at, look_at_photos, rotate_expanded
from supervisor.evaluation.scoring import Sample
from supervisor.evaluation.sighting import Sighting
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.perception.frames import read_image
from supervisor.perception.landmarkers import RunMode
from supervisor.perception.pipeline import PerceptionPipeline

Photos = list[tuple[Sample, Path]]


@pytest.fixture(scope="session")
def pipeline(hand_model_path: Path, pose_model_path: Path) -> Iterator[PerceptionPipeline]:
    """One real pipeline for the session (closed at the end)."""
    pipe = PerceptionPipeline(PerceptionConfig(), ProximityConfig(), hand_model=hand_model_path,
                              pose_model=pose_model_path, mode=RunMode.IMAGE)
    try:
        yield pipe
    finally:
        pipe.close()


def _photos(folder: Path) -> Photos:
    return [(s, folder / s.file) for s in load_manifest(folder / "MANIFEST.csv")]


@pytest.fixture(scope="session")
def dev_photos(data_dir: Path) -> Photos:
    """The gesture photos of ../shared/data (262)."""
    return _photos(data_dir)


@pytest.fixture(scope="session")
def extra_photos(data_extra_dir: Path) -> Photos:
    """The gesture photos of ../shared/data-extra (237)."""
    return _photos(data_extra_dir)


@pytest.fixture(scope="session")
def extra_2_photos(data_extra_2_dir: Path) -> Photos:
    """The gesture photos of ../shared/data-extra-2 (269)."""
    return _photos(data_extra_2_dir)


@pytest.fixture(scope="session")
def sightings(pipeline: PerceptionPipeline, dev_photos: Photos, extra_photos: Photos) -> list[Sighting]:
    """Both sets through the real pipeline, pointing photos also rotated (no cache: for real)."""
    return look_at_photos([*dev_photos, *extra_photos], lambda: pipeline, rotate_pointing=True,
                          close=False)


@pytest.fixture(scope="session")
def all_sightings(pipeline: PerceptionPipeline, sightings: list[Sighting],
                  extra_2_photos: Photos) -> list[Sighting]:
    """Every development source (all three sets, 27 sources): the issue's leave-one-source-out."""
    return [*sightings, *look_at_photos(extra_2_photos, lambda: pipeline, rotate_pointing=True, close=False)]


@pytest.fixture(scope="session")
def upright(sightings: list[Sighting]) -> list[Sighting]:
    return [s for s in sightings if s.rotation_deg == 0]


@pytest.fixture(scope="session")
def operator_hands(upright: list[Sighting]) -> list[tuple[Sample, HandLandmarks]]:
    """(sample, operator hand) of every upright photo of both sets where a hand was found."""
    found = []
    for s in upright:
        operator = s.operator()
        if operator is not None:
            found.append((s.sample, operator[0]))
    return found


@pytest.fixture(scope="session")
def rotated_thumbs_up(pipeline: PerceptionPipeline, dev_photos: Photos) -> list[Sighting]:
    """The dev thumbs-up photos turned sideways (90, 270) and upside down (180)."""
    found = []
    for sample, path in dev_photos:
        if sample.label == "thumbs_up":
            image = read_image(path)
            found += [look_at(pipeline, sample, rotate_expanded(image, r), r) for r in (90, 180, 270)]
    return found
