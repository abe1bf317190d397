"""Recognition by distance: each labelled photo turned into the frame an operator at 1.5-4 m gives.

The operator commands the robot from 1.5-4 m (nearer, speed and separation monitoring stops it).
No development photo was taken there, so the frames are built (:func:`operator_frame`):

1. the photo's operator hand, as the pipeline found it at full size, gives its **palm length in
   pixels** (wrist to middle-finger MCP, in 3D pixels so that a palm seen edge-on keeps its
   length, as :mod:`supervisor.gestures.face` measures it);
2. the camera model (``proximity.camera``: 1280x720, 60° by default) gives the palm length an
   adult palm of :data:`PALM_LENGTH_M` has at the distance: ``focal_px x PALM_LENGTH_M /
   distance`` (at 3 m, 35 px);
3. the **whole photo** is scaled by the ratio (shrunk with pixel averaging, as a camera's pixels
   average the scene; enlarged when a close-up's hand is smaller than that, which only blurs it),
   so whatever the photo holds of the person (face, shoulders, arm) keeps its true size against
   the hand and the pose model sees the body where the photo has one;
4. it is placed into a grey frame of the camera's size with the hand's centre where an operator
   standing on the optical axis holds a hand out beside the body (:data:`HAND_BESIDE_BODY_M` to
   the side, at the camera's height); what falls outside the frame is cut off.

A photo in which no look found a hand at full size has no palm to measure: its palm is taken as
:data:`FALLBACK_PALM_OF_SHORTER_SIDE` of the photo's shorter side (a hand near the lens, as in most
such photos) and its centre as the photo's, so an empty-room negative is still shown at the
distance's scale. Every scale depends on the photo alone, so a subset scores each photo as the
whole set does. The frame then goes through the real pipeline
(:meth:`PerceptionPipeline.observe`, IMAGE mode as ``evaluate`` runs stills: first look, the
pose-guided second look, zoom-out and close-up looks as configured) and is classified with the
shipped borders and checks (with ``--loso``: each photo with the borders and checks chosen
without its source, so the table is held out as the photos are). Limits: the background round
a photo is flat grey, not a room; a close-up's body is not there (the second look needs the
pose's wrist and elbow), so such photos test the first look alone; no motion blur, noise or
compression a real camera adds at that range.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from supervisor.evaluation.runner import Case, Progress, cases_of, classify, look_at
from supervisor.evaluation.scoring import Outcome, Rates, Report, Sample, report
from supervisor.evaluation.sighting import LOOK_ORDER, Sighting
from supervisor.evaluation.sighting_cache import SightingCache
from supervisor.gestures.landmarks import HandLandmarks, Landmark
from supervisor.perception.frames import read_image
from supervisor.perception.pipeline import PerceptionPipeline
from supervisor.proximity.camera import CameraGeometry

Image = npt.NDArray[np.uint8]

#: The distances reported by default (metres): the operator's range with the envelope on.
DISTANCES_M: tuple[float, ...] = (1.5, 2.0, 3.0, 4.0)
#: Adult palm length, wrist joint to middle-finger MCP joint (anthropometric palm length from
#: the wrist crease is ~0.10-0.11 m; MediaPipe's wrist point sits a little beyond the crease).
PALM_LENGTH_M = 0.095
#: Where the operator holds the hand: this far beside the body's centre line, at camera height.
HAND_BESIDE_BODY_M = 0.3
#: The palm length assumed for a photo in which no look found a hand, of its shorter side.
FALLBACK_PALM_OF_SHORTER_SIDE = 0.25
BACKGROUND = 128


def palm_px(hand: HandLandmarks) -> float:
    """The hand's palm length in pixels (wrist to middle MCP, 3D pixels)."""
    px3 = hand.image_px3
    return float(np.linalg.norm(px3[Landmark.MIDDLE_MCP] - px3[Landmark.WRIST]))


def palm_px_at(camera: CameraGeometry, distance_m: float, palm_m: float = PALM_LENGTH_M) -> float:
    """The palm length in pixels the camera model gives for an adult hand ``distance_m`` away."""
    return camera.focal_px * palm_m / distance_m


def frame_key(camera: CameraGeometry, distance_m: float) -> str:
    """Everything the frames of one distance depend on, for a cache key."""
    return (f"distance={distance_m:g}m|palm={PALM_LENGTH_M}|beside={HAND_BESIDE_BODY_M}|"
            f"fallback={FALLBACK_PALM_OF_SHORTER_SIDE}|grey={BACKGROUND}|"
            f"camera={camera.focal_px:.2f}@{camera.width_px}x{camera.height_px}")


def hand_centre_at(camera: CameraGeometry, distance_m: float) -> tuple[float, float]:
    """Where in the frame the operator's hand is (see the module docstring, step 4)."""
    return (camera.width_px / 2.0 + camera.focal_px * HAND_BESIDE_BODY_M / distance_m,
            camera.height_px / 2.0)


def operator_frame(image: Image, scale: float, hand_centre_px: tuple[float, float],
                   camera: CameraGeometry, distance_m: float) -> Image:
    """``image`` scaled by ``scale`` into a grey frame of the camera's size, the point
    ``hand_centre_px`` of the photo landing at :func:`hand_centre_at`."""
    height, width = image.shape[:2]
    new_w, new_h = max(1, round(width * scale)), max(1, round(height * scale))
    interpolation = cv2.INTER_AREA if scale < 1.0 else cv2.INTER_LINEAR
    scaled = cv2.resize(image, (new_w, new_h), interpolation=interpolation)
    frame = np.full((camera.height_px, camera.width_px, 3), BACKGROUND, dtype=np.uint8)
    target_x, target_y = hand_centre_at(camera, distance_m)
    x0 = round(target_x - hand_centre_px[0] * new_w / width)
    y0 = round(target_y - hand_centre_px[1] * new_h / height)
    # the part of the scaled photo that falls inside the frame
    fx0, fy0 = max(0, x0), max(0, y0)
    fx1, fy1 = min(camera.width_px, x0 + new_w), min(camera.height_px, y0 + new_h)
    if fx1 > fx0 and fy1 > fy0:
        frame[fy0:fy1, fx0:fx1] = scaled[fy0 - y0 : fy1 - y0, fx0 - x0 : fx1 - x0]
    return frame


@dataclass(frozen=True, slots=True)
class Placement:
    """How one photo is shown at the distances: its palm length and the photo point that becomes
    the hand's centre, both in the photo's pixels; ``measured`` False: the fallback (no hand)."""

    palm_px: float
    hand_centre_px: tuple[float, float]
    measured: bool

    def scale_for(self, target_palm_px: float) -> float:
        return target_palm_px / self.palm_px


def placement(sighting: Sighting, width: int, height: int) -> Placement:
    """Palm and hand centre of one upright ``width`` x ``height`` photo, from what the pipeline
    saw in it at full size."""
    found = sighting.operator()
    if found is not None and (palm := palm_px(found[0])) > 1.0:
        centre = found[0].image_px.mean(axis=0)
        return Placement(palm, (float(centre[0]), float(centre[1])), measured=True)
    return Placement(FALLBACK_PALM_OF_SHORTER_SIDE * min(width, height), (width / 2.0, height / 2.0),
                     measured=False)


@dataclass(frozen=True, slots=True)
class AtDistance:
    """What the pipeline made of every photo at one distance."""

    distance_m: float
    target_palm_px: float
    sightings: list[Sighting]
    outcomes: list[Outcome]
    body_seen: frozenset[Sample]  # photos in which the pose saw a face at full size

    def report(self, *, body_seen: bool | None = None) -> Report:
        """The scoring; ``body_seen`` True/False: only the photos whose full-size view did / did
        not show the pose a face (a person, not just a hand)."""
        rows = [o for o in self.outcomes if body_seen is None or (o.sample in self.body_seen) == body_seen]
        return report(rows)

    def report_where_pose_saw_a_face(self) -> Report:
        """The scoring of the frames in which the pose found a face at this distance: the person
        was seen, so the second look could run."""
        return report(o for o, s in zip(self.outcomes, self.sightings, strict=True) if s.faces)

    def palm_px_found(self) -> float | None:
        """Median palm length of the operator hands found in the built frames (the check that a
        frame shows the hand at the scale intended)."""
        palms = [palm_px(found[0]) for s in self.sightings if (found := s.operator()) is not None]
        return statistics.median(palms) if palms else None


def look_at_distances(
    photos: Sequence[tuple[Sample, Path]],
    full_size: Sequence[Sighting],
    pipeline_factory: Callable[[], PerceptionPipeline],
    camera: CameraGeometry,
    distances_m: Iterable[float] = DISTANCES_M,
    *,
    cache_for: Callable[[float], SightingCache] | None = None,
    progress: Progress | None = None,
    classify_cases: Callable[[list[Case]], list[Outcome]] = classify,
) -> list[AtDistance]:
    """Every upright photo at every distance through the pipeline (created only on a cache miss).

    ``full_size`` holds what the pipeline saw in each photo as it is (rotated views are ignored).
    ``cache_for(distance)`` gives the cache of that distance's frames (its key must name the
    distance, :data:`PALM_LENGTH_M` and the camera). ``classify_cases``: the shipped classifier,
    or (``evaluate --loso --distance``) each source's held-out choice.

    Raises:
        ModelError: MediaPipe failed; SourceError: a photo cannot be read.
    """
    upright = {s.sample: s for s in full_size if s.rotation_deg == 0}
    bodies = frozenset(sample for sample, s in upright.items() if s.faces)
    pipeline: PerceptionPipeline | None = None
    results = []
    try:
        for distance in distances_m:
            target = palm_px_at(camera, distance)
            cache = cache_for(distance) if cache_for is not None else None
            sightings = []
            for sample, path in photos:
                sighting = cache.get(path, 0) if cache is not None else None
                if sighting is None or sighting.sample != sample:
                    if pipeline is None:
                        pipeline = pipeline_factory()
                    image = read_image(path)
                    place = placement(upright[sample], image.shape[1], image.shape[0])
                    frame = operator_frame(image, place.scale_for(target), place.hand_centre_px,
                                           camera, distance)
                    sighting = look_at(pipeline, sample, frame)
                    if cache is not None:
                        cache.put(path, sighting)
                sightings.append(sighting)
                if progress is not None:
                    progress.step(f"{distance:g} m {sample.file}")
            outcomes = classify_cases(cases_of(sightings))
            results.append(AtDistance(distance, target, sightings, outcomes, bodies))
    finally:
        if pipeline is not None:
            pipeline.close()
    return results


def distance_rows(results: Sequence[AtDistance]) -> list[dict[str, object]]:
    """The distance table as data (``evaluate --distance --json``)."""
    rows = []
    for r in results:
        every, body = r.report().overall, r.report(body_seen=True).overall
        found = r.palm_px_found()
        rows.append({
            "distance_m": r.distance_m,
            "palm_px": round(r.target_palm_px, 1),
            "palm_px_found_median": None if found is None else round(found, 1),
            **every.as_dict(),
            "body_seen": _brief(body),
            "pose_saw_a_face": _brief(r.report_where_pose_saw_a_face().overall),
            "found_by_look": {look: sum(o.look == look for o in r.outcomes)
                              for look in LOOK_ORDER},
        })
    return rows


def _brief(r: Rates) -> dict[str, object]:
    return {"photos": r.photos, "accuracy": round(r.accuracy, 4), "missed_stop": r.missed_stop,
            "stop_photos": r.stop_photos, "false_motion": r.false_motion, "false_stop": r.false_stop,
            "negatives": r.negatives}


def _frac(part: int, whole: int) -> str:
    return f"{part}/{whole} ({part / whole:.1%})" if whole else "-"


def distance_table(results: Sequence[AtDistance], *, held_out: bool = False) -> str:
    """One line per distance: palm size, the three rates, accuracy, recall, detection, looks."""
    how = "held out by source" if held_out else "shipped classifier"
    lines = [f"BY DISTANCE ({how}; camera model; palm {PALM_LENGTH_M} m; whole photo scaled, see "
             "docs/recognition.md):",
             f"{'dist':>5} {'palm px':>7}  {'accuracy':>16}  {'missed stop':>14}  {'false motion':>14}  "
             f"{'false stop':>14}  {'hand found':>16}  looks (first/second/zoom/close/far)"]
    for r in results:
        o = r.report().overall
        looks = "/".join(str(sum(x.look == k for x in r.outcomes))
                         for k in LOOK_ORDER)
        lines.append(f"{r.distance_m:4.1f}m {r.target_palm_px:7.1f}  {_frac(o.correct, o.photos):>16}  "
                     f"{_frac(o.missed_stop, o.stop_photos):>14}  {_frac(o.false_motion, o.negatives):>14}  "
                     f"{_frac(o.false_stop, o.negatives):>14}  {_frac(o.detected, o.photos):>16}  {looks}")
        recall = ", ".join(f"{k} {right}/{n}" for k, (right, n) in o.recall.items())
        lines.append(f"{'':14}recall: {recall}")
        for what, b in (("photos showing a face at full size", r.report(body_seen=True).overall),
                        ("frames in which the pose found a face", r.report_where_pose_saw_a_face().overall)):
            lines.append(f"{'':14}{what} ({b.photos}): accuracy "
                         f"{_frac(b.correct, b.photos)}, missed stop {_frac(b.missed_stop, b.stop_photos)}, "
                         f"false motion {_frac(b.false_motion, b.negatives)}")
    return "\n".join(lines)
