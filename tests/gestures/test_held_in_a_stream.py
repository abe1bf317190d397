"""The hard negatives held in front of a stream: no frame reads as a motion gesture.

``evaluate`` and the other gesture tests look at stills (IMAGE mode: the palm detector's crop of
every photo). The daemon runs in VIDEO mode, where from the second frame on MediaPipe reads the
hand on the crop its previous landmarks give, so the same hand is read on other crops; a
shape the still reads as ``unknown`` may read otherwise there. A "little bit" pinch (index half
bent over a thumb held beside it, linto-ai's "no") did: ``unknown`` as a still, pointing on
every tracked frame, until pointing asked for a straight index.

Real hand landmarker in VIDEO mode on every negative photo of both sets, held still for a
fifth of a second at 30 fps; faces come from the still's pose (the pose does not change while
the photo is held).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from supervisor.config.perception import HandsConfig
from supervisor.evaluation.scoring import Sample
from supervisor.evaluation.sighting import Sighting
from supervisor.gestures.classifier import MOTION_GESTURES, classify_hand
from supervisor.perception.frames import Frame, read_image
from supervisor.perception.landmarkers import HandLandmarkerEdge, RunMode

pytestmark = [pytest.mark.models, pytest.mark.data]

HELD_FRAMES = 6


def test_no_negative_held_in_front_of_a_stream_reads_as_motion_on_any_frame(
    hand_model_path: Path, sightings: list[Sighting], dev_photos: list[tuple[Sample, Path]],
    extra_photos: list[tuple[Sample, Path]],
) -> None:
    faces = {s.sample: s.faces for s in sightings if s.rotation_deg == 0}
    negatives = [(s, p) for s, p in (*dev_photos, *extra_photos) if s.label == "negative"]
    assert len(negatives) >= 100
    motion, hands_read = [], 0
    for sample, path in negatives:
        image = read_image(path)
        stream = HandLandmarkerEdge(hand_model_path, HandsConfig(), RunMode.VIDEO)
        try:
            for k in range(HELD_FRAMES):
                for hand in stream.detect(Frame(image, k / 30, k)):
                    hands_read += 1
                    gesture = classify_hand(hand, faces=faces[sample]).gesture
                    if gesture in MOTION_GESTURES:
                        motion.append((sample.file, k, gesture.value))
        finally:
            stream.close()
    assert hands_read >= 80 * HELD_FRAMES  # the stream does find the hands (about 83 photos)
    assert motion == []
