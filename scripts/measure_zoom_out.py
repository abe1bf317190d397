#!/usr/bin/env python3
"""How far the zoom-out look pads, chosen leave-one-source-out (docs/recognition.md).

Usage::

    .venv/bin/python scripts/measure_zoom_out.py [DATA/MANIFEST.csv ...]

(default: ``../shared/data`` and ``../shared/data-extra``). Every photo, and every pointing
photo rotated in 45° steps, that the hand landmarker finds no hand in is padded by each
variant (fraction of the larger side on each side × black or repeated edge × small frames
first upscaled to 256 px or not) and looked at again. A variant's gain on a set of frames is
the policy's: +1 for a command gesture now read right, -5 for a negative now read as a motion
gesture, -1 for one now read as stop. A frame the padded look finds no hand in goes on to the
close-up look, as in the pipeline, so a variant is judged by what the two find together. For
each source the variant with the best gain on the *other* sources is chosen and scored on it;
the pooled held-out gain is printed beside each fixed variant's.
"""

from __future__ import annotations

import os
import sys
from collections import Counter
from pathlib import Path

import cv2
import numpy as np

from supervisor.config.perception import HandsConfig
from supervisor.evaluation.runner import every_view
from supervisor.evaluation.scoring import Sample, look_gain
from supervisor.gestures.classifier import classify_hand
from supervisor.perception.close_up import LandmarkModel, close_up_look
from supervisor.perception.frames import Frame
from supervisor.perception.landmarkers import HandLandmarkerEdge, RunMode

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
Variant = tuple[float, str, int]
VARIANTS: list[Variant] = [(f, b, u) for f in (0.15, 0.25, 0.5, 0.75, 1.0)
                           for b in ("black", "replicate") for u in (0, 256)]


def zoomed(image: np.ndarray, variant: Variant) -> np.ndarray:
    fraction, border, upscale_to = variant
    if upscale_to and max(image.shape[:2]) < upscale_to:
        k = upscale_to / max(image.shape[:2])
        image = cv2.resize(image, None, fx=k, fy=k, interpolation=cv2.INTER_CUBIC)
    pad = round(fraction * max(image.shape[:2]))
    mode = cv2.BORDER_CONSTANT if border == "black" else cv2.BORDER_REPLICATE
    return cv2.copyMakeBorder(image, pad, pad, pad, pad, mode, value=(0, 0, 0))


def main(argv: list[str]) -> int:
    manifests = [Path(a) for a in argv] or [SHARED / d / "MANIFEST.csv" for d in ("data", "data-extra")]
    model = Path(os.environ.get("GESTURE_SUPERVISOR_HAND_MODEL", SHARED / "models" / "hand_landmarker.task"))
    edge = HandLandmarkerEdge(model, HandsConfig(), RunMode.IMAGE)
    close_up = LandmarkModel(model)
    missed: list[tuple[Sample, int, np.ndarray]] = []
    for sample, rotation, view in every_view(manifests):
        if not edge.detect(Frame(view, 0.0, 0)):
            missed.append((sample, rotation, view))
    print(f"frames without a hand: {len(missed)} ({Counter(s.label for s, _, _ in missed)})")
    gains: dict[Variant, list[tuple[str, int, int]]] = {}
    for variant in VARIANTS:
        rows = []
        for sample, rotation, view in missed:
            hands = edge.detect(Frame(zoomed(view, variant), 0.0, 0)) or close_up_look(view, close_up)
            read = classify_hand(max(hands, key=lambda h: h.area_px())).gesture.value if hands else "no_hand"
            rows.append((sample.source, rotation, look_gain(sample, read)))
        gains[variant] = rows
        print(f"  {variant}: gain {sum(g for _, _, g in rows)}")
    edge.close()
    sources = sorted({s.source for s, _, _ in missed})

    def on(variant: Variant, left_out: str, inside: bool, rotated: bool | None = None) -> int:
        return sum(g for source, rotation, g in gains[variant] if (source == left_out) == inside
                   and (rotated is None or (rotation != 0) == rotated))

    everywhere = max(VARIANTS, key=lambda v: sum(g for _, _, g in gains[v]))
    print(f"chosen on all sources: {everywhere}")
    held_out = 0
    for source in sources:
        chosen = max(VARIANTS, key=lambda v: on(v, source, False))  # first best: the smaller pad
        scored = on(chosen, source, True)
        held_out += scored
        print(f"  left out {source}: chosen {chosen}, gain there {scored}", end="")
        if chosen != everywhere:  # what the per-fold choice costs against the shipped one, by kind
            upright = [on(v, source, True, False) for v in (chosen, everywhere)]
            rotated = [on(v, source, True, True) for v in (chosen, everywhere)]
            print(f" (upright {upright[0]} vs {upright[1]}, rotated {rotated[0]} vs {rotated[1]})", end="")
        print()
    print(f"pooled held-out gain of the choice made on the other sources: {held_out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
