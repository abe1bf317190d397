#!/usr/bin/env python3
"""How far any classifier could take rotated pointing on these landmarks (the issue's 97 %).

Usage::

    .venv/bin/python scripts/measure_rotated_ceiling.py [--cache DIR] [DATA/MANIFEST.csv ...]

(default: ``../shared/data`` and ``../shared/data-extra``). Every pointing photo, turned in 45°
steps, goes through the still pipeline as in ``evaluate --rotate-pointing``. Each view the
classifier gets wrong is put down to one cause:

- *no hand*: no look found one;
- *too small to judge*: the hand's palm is below ``min_palm_px`` (or its landmarks are
  degenerate);
- *index read bent*: the landmark model puts the index at a curl no straight finger has (at or
  above ``finger_extended_below_deg``), so no rule or model on these landmarks can call it
  pointing;
- *index read straight*: the index looks extended, and another finger, the thumb or the
  direction is what is wrong; a better classifier could in principle get these.

Then the operator hand is read again on four more crops, from the same landmark model
(through LiteRT, as the close-up look runs it): the crop MediaPipe's tracking derives from the
hand's landmarks, the one derived from that read, and the first turned by ±20°. The *oracle*
counts a view as right when any of the five reads is: an upper bound for any way of combining
them. Both bounds add every view without a hand as if a look found it and read it right.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from supervisor.evaluation.manifest import load_manifest
from supervisor.evaluation.runner import look_at_photos, rotate_expanded
from supervisor.evaluation.scoring import Outcome, Sample
from supervisor.evaluation.sighting_cache import SightingCache
from supervisor.files.config_file import load_config
from supervisor.gestures.classifier import DEFAULT_PARAMS, GestureResult, classify_hand, measure_hand
from supervisor.gestures.face import FaceZone
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.perception.close_up import INPUT_PX, LandmarkModel, hand_rect
from supervisor.perception.frames import read_image
from supervisor.perception.landmarkers import RunMode
from supervisor.perception.models import ModelKind, resolve_model
from supervisor.perception.pipeline import PerceptionPipeline
from supervisor.perception.second_look import mapped_to_frame, square_crop, warp_square
from supervisor.vocabulary import Gesture

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
TURNS_DEG = (-20.0, 20.0)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("manifests", nargs="*", type=Path)
    parser.add_argument("--cache", type=Path, help="keep the pipeline's sightings here between runs")
    args = parser.parse_args(argv)
    manifests = args.manifests or [SHARED / d / "MANIFEST.csv" for d in ("data", "data-extra")]
    cfg = load_config()
    hand_model = resolve_model(ModelKind.HAND, cfg.perception.models).path
    pose_model = resolve_model(ModelKind.POSE, cfg.perception.models).path
    photos = [(s, m.parent / s.file) for m in manifests for s in load_manifest(m)
              if s.label == Gesture.POINTING.value]

    def pipeline() -> PerceptionPipeline:
        return PerceptionPipeline(cfg.perception, cfg.proximity, hand_model=hand_model,
                                  pose_model=pose_model, mode=RunMode.IMAGE)

    cache = SightingCache(args.cache, f"ceiling|{hand_model}|{pose_model}")
    sightings = look_at_photos(photos, pipeline, rotate_pointing=True, cache=cache)
    model = LandmarkModel(hand_model)
    paths = dict(photos)
    last_read: dict[Sample, np.ndarray] = {}  # the last photo only: its rotations follow it
    causes: Counter[str] = Counter()
    straight_but: Counter[str] = Counter()
    oracle_right = 0
    for seen in sightings:
        found = seen.operator()
        if found is None:
            causes["no hand"] += 1
            continue
        if seen.sample not in last_read:
            last_read = {seen.sample: read_image(paths[seen.sample])}
        image = rotate_expanded(last_read[seen.sample], seen.rotation_deg)
        reads = [found[0], *_reads_again(image, found[0], model)]
        right = [_right(seen.sample, seen.rotation_deg, hand, seen.faces) for hand in reads]
        oracle_right += any(right)
        if right[0]:
            causes["right"] += 1
            continue
        features = measure_hand(found[0])
        if features is None:
            causes["too small to judge"] += 1
        elif features.shape.curl_deg[0] >= DEFAULT_PARAMS.finger_extended_below_deg:
            causes["index read bent"] += 1
        else:
            causes["index read straight"] += 1
            straight_but[_what_else(classify_hand(found[0], faces=seen.faces))] += 1
    views = len(sightings)
    print(f"rotated pointing views: {views}; right {causes['right']} ({causes['right'] / views:.1%})")
    for cause in ("no hand", "too small to judge", "index read bent", "index read straight"):
        print(f"  wrong, {cause}: {causes[cause]}")
    for what, count in straight_but.most_common():
        print(f"    {what}: {count}")
    best_classifier = causes["right"] + causes["index read straight"] + causes["no hand"]
    print(f"a classifier right on every view with a straight index, every missing hand found: "
          f"{best_classifier} ({best_classifier / views:.1%})")
    oracle = oracle_right + causes["no hand"]
    print(f"oracle over 5 reads of each hand, every missing hand found: {oracle} ({oracle / views:.1%})")
    return 0


def _reads_again(image: np.ndarray, hand: HandLandmarks, model: LandmarkModel) -> list[HandLandmarks]:
    """The hand read on its tracking crop, on the crop of that read, and on the first turned."""
    height, width = image.shape[:2]
    rgb = np.ascontiguousarray(image[:, :, ::-1])

    def read(on: HandLandmarks, turn: float = 0.0) -> HandLandmarks:
        centre, side, rotation = hand_rect(on)
        window = square_crop(centre, side, rotation + turn, INPUT_PX)
        return mapped_to_frame(model.run(warp_square(rgb, window, INPUT_PX)).hand, window, width, height)

    tracked = read(hand)
    return [tracked, read(tracked), *(read(hand, turn) for turn in TURNS_DEG)]


def _what_else(result: GestureResult) -> str:
    """What keeps a hand with a straight index from reading as pointing: the first unmet need."""
    m = result.memberships
    assert m is not None  # only asked of hands that were measured
    if result.gesture is Gesture.POINTING:
        return "pointing in the wrong sector"
    needs = [("middle finger read extended or half bent", m.folded[1]),
             ("ring finger read extended or half bent", m.folded[2]),
             ("pinky read extended", 1.0 - m.extended[3]), ("thumb read out", m.folded[4]),
             ("index read towards the lens", m.index_in_plane)]
    what, met = min(needs, key=lambda need: need[1])
    return what if met < 0.5 else "on a face"


def _right(sample: Sample, rotation: int, hand: HandLandmarks, faces: tuple[FaceZone, ...]) -> bool:
    result = classify_hand(hand, faces=faces)
    return Outcome(sample, result.gesture.value, result.direction, result.confidence, rotation).right_sector


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
