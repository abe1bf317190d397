#!/usr/bin/env python3
"""Every photo held up to the daemon's stream path: what the decision core would be given.

Usage::

    .venv/bin/python scripts/measure_held_stream.py [--seconds S] [DATA/MANIFEST.csv ...]

(default: every development set, ``../shared/data``, ``data-extra`` and ``data-extra-2``; 1 s;
``--upright``: no rotated views). ``evaluate`` scores stills (IMAGE mode: every photo read once
on the palm detector's crop). The daemon runs in VIDEO
mode, where MediaPipe reads a hand on the crop its last landmarks give, the landmarks are
smoothed, the second, zoom-out and close-up looks back off and spread their work over frames,
and the evidence filter turns frames into the evidence the state machine acts on. Here one
pipeline, as ``run`` builds it from ``config/default.yaml``, sees each photo (and each pointing
photo turned in 45° steps) held still for ``--seconds`` at 30 frames/s, after half a second of
black frames that end the last photo's tracks. The looks' back-off and scan carry on from
photo to photo, as they do when a hand appears in front of a running camera.

A photo's outcome is the operator evidence at the end of the hold, counted as its gesture only
at or above its binding's ``min_confidence`` (below it the state machine sees no gesture).
Printed as ``evaluate`` prints, plus the negatives that show a motion gesture at or above its
``min_confidence`` on *any* frame of the hold.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from supervisor.evaluation.manifest import load_manifest
from supervisor.evaluation.runner import ROTATIONS_DEG, Progress, every_view
from supervisor.evaluation.scoring import NO_HAND, Outcome, Sample, report
from supervisor.evaluation.text import format_report
from supervisor.files.config_file import load_config
from supervisor.gestures.classifier import MOTION_GESTURES
from supervisor.perception.frames import Frame
from supervisor.perception.landmarkers import RunMode
from supervisor.perception.pipeline import WAIT_FOR_OWN_POSE_S, PerceptionPipeline
from supervisor.vocabulary import Gesture

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
FPS = 30.0
GAP_FRAMES = 3  # black frames, 1/6 s apart, between photos


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("manifests", nargs="*", type=Path)
    parser.add_argument("--seconds", type=float, default=1.0, help="how long each photo is held")
    parser.add_argument("--upright", action="store_true", help="no rotated pointing views")
    args = parser.parse_args(argv)
    sets = ("data", "data-extra", "data-extra-2")
    manifests = args.manifests or [SHARED / d / "MANIFEST.csv" for d in sets]
    cfg = load_config()
    pointing = Gesture.POINTING.value
    turns = 1 if args.upright else len(ROTATIONS_DEG)
    total = sum(turns if s.label == pointing else 1 for m in manifests for s in load_manifest(m))
    progress = Progress(total, sys.stderr)
    held_frames = max(1, round(args.seconds * FPS))
    upright: list[Outcome] = []
    rotated: list[Outcome] = []
    motion_on_a_frame: list[tuple[Sample, int]] = []
    t, index = 0.0, 0
    with PerceptionPipeline.from_config(cfg.perception, cfg.proximity, RunMode.VIDEO, cfg.gestures) as stream:

        def step(sample: Sample, rotation: int, image: np.ndarray, dt: float) -> Outcome | None:
            """One frame of the stream; the operator evidence as an outcome (None: no hand)."""
            nonlocal t, index
            t, index = t + dt, index + 1
            result = stream.process(Frame(image, t, index), pose_wait_s=WAIT_FOR_OWN_POSE_S)
            hand = None if result.sample is None else result.sample.hand
            if hand is None:
                return None
            binding = cfg.gestures.binding(hand.gesture)
            if binding is None or hand.confidence < binding.min_confidence:
                return Outcome(sample, Gesture.UNKNOWN.value, None, hand.confidence, rotation)
            return Outcome(sample, hand.gesture.value, hand.direction, hand.confidence, rotation)

        for sample, rotation, image in every_view(manifests):
            if args.upright and rotation:
                continue
            black = np.zeros_like(image)
            for _ in range(GAP_FRAMES):
                step(sample, rotation, black, 1.0 / 6.0)
            reads = [step(sample, rotation, image, 1.0 / FPS) for _ in range(held_frames)]
            if sample.label == "negative" and any(
                r is not None and Gesture(r.predicted) in MOTION_GESTURES for r in reads
            ):
                motion_on_a_frame.append((sample, rotation))
            last = reads[-1] or Outcome(sample, NO_HAND, rotation_deg=rotation)
            if rotation == 0:
                upright.append(last)
            if sample.label == pointing:
                rotated.append(last)
            progress.step(sample.file)
    print(f"each photo held {held_frames} frames ({held_frames / FPS:.2f} s) in front of the stream path")
    print(format_report(report(upright, rotated)))
    negatives = sum(o.sample.label == "negative" for o in upright)
    print(f"\nnegatives with a motion gesture on any frame of the hold: {len(motion_on_a_frame)} "
          f"of {negatives}")
    for sample, _ in motion_on_a_frame:
        print(f"  {sample.file}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
