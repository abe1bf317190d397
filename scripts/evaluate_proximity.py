#!/usr/bin/env python3
"""Measure the person-distance model on the labelled people in the development set.

1. **Ordering on photos.** The 20 COCO photos in ``people/`` are labelled near / medium / far by
   eye. Per photo the person that counts is the *most prominent* one: the largest bounding box
   (area) of landmarks with a score of at least ``proximity.estimator.min_landmark_score``.
   COCO's camera intrinsics are unknown, so every photo is assumed to span 60° across its
   *longer* side (a typical phone or compact camera; portrait photos are a camera held upright,
   so the sensor's wide side is the image height). Ordering does not depend on the angle, only
   the printed metres do. Every pair of photos with different labels is correct when the distances
   order like the labels. A photo where no person is detected has no distance: ``ordering`` is
   over photos with a detection, ``ordering_strict`` counts every pair with such a photo as wrong.

2. **The walking clip.** ``assemblyai__video__walking.mp4``: a man walks towards the camera, other
   people sit behind him. PoseLandmarker in VIDEO mode, every person tracked by the Kalman
   distance tracker; the operator is the largest person (bounding-box area) of each frame. The
   Spearman correlation between frame index and the operator's smoothed distance must be
   strongly negative. The same detections are tracked once more with every third frame and a
   10-frame gap removed, to show the tracker bridging missed detections.

The pose landmarker runs through the project's perception edge with lowered score thresholds
(``--min-confidence``, default 0.2): at MediaPipe's default 0.5 the lite model misses five of the
twenty photos.

Usage::

    .venv/bin/python scripts/evaluate_proximity.py [--data DIR] [--model FILE] [--json]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path

import cv2
import numpy as np
from scipy.stats import spearmanr

from supervisor.config.perception import PoseConfig
from supervisor.config.proximity import CameraConfig, ProximityConfig
from supervisor.perception.frames import Frame, read_image
from supervisor.perception.landmarkers import PoseLandmarkerEdge, RunMode
from supervisor.proximity.camera import CameraGeometry, focal_from_fov
from supervisor.proximity.people import observe_people
from supervisor.proximity.tracker import DistanceTracker, PersonObservation

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
LABEL_RANK = {"near": 0, "medium": 1, "far": 2}
WALKING_CLIP = "people/assemblyai__video__walking.mp4"
ASSUMED_FOV_DEG = 60.0


@dataclass(frozen=True)
class PhotoResult:
    file: str
    label: str
    persons: int
    distance_m: float | None
    sigma_m: float | None
    cues: tuple[str, ...]


def _area(obs: PersonObservation) -> float:
    return obs.bbox[2] * obs.bbox[3]


def most_prominent(observations: tuple[PersonObservation, ...]) -> PersonObservation | None:
    """The person that counts in a photo: the largest landmark box."""
    return max(observations, key=_area, default=None)


def camera_for(width: int, height: int, fov_deg: float) -> CameraGeometry:
    """A camera whose field of view ``fov_deg`` spans the longer image side."""
    focal = focal_from_fov(fov_deg, max(width, height))
    return CameraGeometry.from_config(
        CameraConfig(
            image_width_px=width, image_height_px=height, focal_length_px=focal, horizontal_fov_deg=None
        )
    )


def pair_ordering(results: list[PhotoResult]) -> tuple[int, int, int]:
    """(correct pairs, pairs with both distances, all pairs with different labels)."""
    correct = ranged = total = 0
    for a, b in combinations(results, 2):
        if a.label == b.label:
            continue
        total += 1
        if a.distance_m is None or b.distance_m is None:
            continue
        ranged += 1
        near, far = (a, b) if LABEL_RANK[a.label] < LABEL_RANK[b.label] else (b, a)
        assert near.distance_m is not None and far.distance_m is not None
        correct += near.distance_m < far.distance_m
    return correct, ranged, total


def evaluate_photos(
    data: Path, model: Path, pose_cfg: PoseConfig, cfg: ProximityConfig, fov_deg: float
) -> list[PhotoResult]:
    rows = [
        r
        for r in csv.DictReader((data / "MANIFEST.csv").open(newline="", encoding="utf-8"))
        if r["file"].startswith("people/") and r["label"] in LABEL_RANK
    ]
    results: list[PhotoResult] = []
    edge = PoseLandmarkerEdge(model, pose_cfg, RunMode.IMAGE)
    try:
        for index, row in enumerate(rows):
            image = read_image(data / row["file"])
            frame = Frame(image, float(index), index)
            poses = edge.detect(frame)
            observations = observe_people(poses, camera_for(frame.width, frame.height, fov_deg), cfg)
            best = most_prominent(observations)
            results.append(
                PhotoResult(
                    file=row["file"],
                    label=row["label"],
                    persons=len(poses),
                    distance_m=None if best is None else best.estimate.distance_m,
                    sigma_m=None if best is None else best.estimate.sigma_m,
                    cues=() if best is None else best.estimate.cues_used,
                )
            )
    finally:
        edge.close()
    return results


def operator_distances(
    per_frame: list[tuple[float, tuple[PersonObservation, ...]]], cfg: ProximityConfig
) -> tuple[list[int], list[float]]:
    """Track everyone; per frame with someone seen, the largest person's smoothed distance."""
    tracker = DistanceTracker(cfg.tracking)
    frames: list[int] = []
    smoothed: list[float] = []
    for index, (t, observations) in enumerate(per_frame):
        seen = [p for p in tracker.update(observations, t) if not p.coasting]
        if seen:
            frames.append(index)
            smoothed.append(max(seen, key=lambda p: p.bbox[2] * p.bbox[3]).distance_m)
    return frames, smoothed


def _rho(frames: list[int], values: list[float]) -> float:
    return float(spearmanr(frames, values, nan_policy="omit").statistic) if len(frames) > 2 else float("nan")


def evaluate_walking(
    data: Path, model: Path, pose_cfg: PoseConfig, cfg: ProximityConfig, fov_deg: float
) -> dict[str, object]:
    capture = cv2.VideoCapture(str(data / WALKING_CLIP))
    if not capture.isOpened():
        raise SystemExit(f"{data / WALKING_CLIP}: cannot open the video")
    fps = capture.get(cv2.CAP_PROP_FPS) or 30.0
    per_frame: list[tuple[float, tuple[PersonObservation, ...]]] = []
    stage_s: list[float] = []  # pose landmarker + distance estimate, per frame
    edge = PoseLandmarkerEdge(model, pose_cfg, RunMode.VIDEO)
    try:
        while True:
            ok, image = capture.read()
            if not ok:
                break
            index = len(per_frame)
            frame = Frame(np.asarray(image, dtype=np.uint8), index / fps, index)
            start = time.perf_counter()
            observations = observe_people(
                edge.detect(frame), camera_for(frame.width, frame.height, fov_deg), cfg
            )
            stage_s.append(time.perf_counter() - start)
            per_frame.append((frame.t_capture, observations))
    finally:
        edge.close()
        capture.release()
    frames, smoothed = operator_distances(per_frame, cfg)
    raw = [
        best.estimate.distance_m if (best := most_prominent(obs)) else float("nan") for _, obs in per_frame
    ]
    # Missed detections: every third frame without anyone, and a 10-frame gap mid-clip.
    dropped = [
        (t, () if i % 3 == 2 or 60 <= i < 70 else obs) for i, (t, obs) in enumerate(per_frame)
    ]
    frames_dropped, smoothed_dropped = operator_distances(dropped, cfg)
    return {
        "frames": len(per_frame),
        "frames_with_operator": len(frames),
        "max_people_in_frame": max((len(obs) for _, obs in per_frame), default=0),
        "spearman_rho": _rho(frames, smoothed),
        "spearman_rho_raw": _rho(list(range(len(raw))), raw),
        "spearman_rho_with_dropouts": _rho(frames_dropped, smoothed_dropped),
        "first_distance_m": smoothed[0] if smoothed else None,
        "last_distance_m": smoothed[-1] if smoothed else None,
        "distances_m": [round(d, 3) for d in smoothed],
        "pose_stage_ms_p50": float(np.percentile(stage_s, 50) * 1000.0) if stage_s else None,
        "pose_stage_ms_p99": float(np.percentile(stage_s, 99) * 1000.0) if stage_s else None,
    }


def _default_path(env: str, fallback: Path) -> Path:
    value = os.environ.get(env)
    return Path(value) if value else fallback


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--data", type=Path, default=_default_path("GESTURE_SUPERVISOR_DATA", SHARED / "data")
    )
    parser.add_argument(
        "--model",
        type=Path,
        default=_default_path(
            "GESTURE_SUPERVISOR_POSE_MODEL", SHARED / "models/pose_landmarker_lite.rebuilt.task"
        ),
    )
    parser.add_argument(
        "--fov", type=float, default=ASSUMED_FOV_DEG, help="assumed FOV across the longer image side (deg)"
    )
    parser.add_argument("--min-confidence", type=float, default=0.2, help="pose landmarker thresholds")
    parser.add_argument("--skip-video", action="store_true", help="photos only")
    parser.add_argument("--json", action="store_true", help="one JSON object instead of a table")
    args = parser.parse_args(argv)
    for path, what in ((args.data / "MANIFEST.csv", "data set"), (args.model, "pose model")):
        if not path.exists():
            print(f"{path}: {what} not found (see --help)", file=sys.stderr)
            return 2

    c = args.min_confidence
    pose_cfg = PoseConfig(
        num_poses=4, min_detection_confidence=c, min_presence_confidence=c, min_tracking_confidence=c
    )
    cfg = ProximityConfig()
    photos = evaluate_photos(args.data, args.model, pose_cfg, cfg, args.fov)
    correct, ranged, total = pair_ordering(photos)
    report: dict[str, object] = {
        "assumed_fov_deg": args.fov,
        "photos": [p.__dict__ | {"cues": list(p.cues)} for p in photos],
        "photos_ranged": sum(p.distance_m is not None for p in photos),
        "pairs_correct": correct,
        "pairs_ranged": ranged,
        "pairs_total": total,
        "ordering": correct / ranged if ranged else 0.0,
        "ordering_strict": correct / total if total else 0.0,
    }
    if not args.skip_video:
        report["walking"] = evaluate_walking(args.data, args.model, pose_cfg, cfg, args.fov)

    if args.json:
        print(json.dumps(report))
        return 0
    print(f"people photos (assumed FOV {args.fov:.0f}° across the longer side, most prominent person)")
    for p in sorted(photos, key=lambda p: (LABEL_RANK[p.label], p.distance_m or 1e9)):
        dist = "not detected" if p.distance_m is None else f"{p.distance_m:5.2f} m ± {p.sigma_m:4.2f}"
        print(f"  {p.label:6s} {Path(p.file).name:48s} persons {p.persons}  {dist}  {','.join(p.cues)}")
    print(
        f"pair ordering: {correct}/{ranged} = {report['ordering']:.1%} of ranged pairs; "
        f"{correct}/{total} = {report['ordering_strict']:.1%} counting undetected photos as wrong"
    )
    if "walking" in report:
        w = report["walking"]
        assert isinstance(w, dict)
        print(
            f"walking clip: {w['frames_with_operator']}/{w['frames']} frames with the operator, up to "
            f"{w['max_people_in_frame']} people; smoothed distance {w['first_distance_m']:.2f} m -> "
            f"{w['last_distance_m']:.2f} m; Spearman rho {w['spearman_rho']:.3f} "
            f"(raw per-frame {w['spearman_rho_raw']:.3f}, with dropped detections "
            f"{w['spearman_rho_with_dropouts']:.3f}); pose+distance per frame "
            f"p50 {w['pose_stage_ms_p50']:.1f} ms, p99 {w['pose_stage_ms_p99']:.1f} ms"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
