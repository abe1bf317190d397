#!/usr/bin/env python3
"""The close-up look's scan windows, chosen leave-one-source-out (docs/recognition.md).

Usage::

    .venv/bin/python scripts/measure_scan.py [DATA/MANIFEST.csv ...]

(default: ``../shared/data`` and ``../shared/data-extra``). Every photo, and every pointing
photo rotated in 45° steps, in which no earlier look finds a hand (the whole frame, the
zoom-out look, the landmark model on the whole frame) is scanned with each variant of window
sides (fractions of the frame's shorter side). A variant's gain is the policy's: +1 for a
command gesture now read right, -5 for a negative now read as a motion gesture, -1 for one now
read as stop. For each source the variant with the best gain on the *other* sources is chosen
and scored on it; the pooled held-out gain is printed beside each fixed variant's.
"""

from __future__ import annotations

import os
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from supervisor.config.perception import HandsConfig
from supervisor.evaluation.runner import every_view
from supervisor.evaluation.scoring import Sample, look_gain
from supervisor.gestures.classifier import classify_hand
from supervisor.perception.close_up import (
    CloseUpParams,
    LandmarkModel,
    find_in_windows,
    scan_windows,
    whole_frame,
)
from supervisor.perception.frames import Frame
from supervisor.perception.landmarkers import HandLandmarkerEdge, RunMode
from supervisor.perception.zoom_out import ZoomOut

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
#: Fewest windows first (6, 12, 18, 24, 36, 42 on a 640x480 frame): a tie goes to the cheaper scan.
#: The windows are tried in this order, so each set is also tried larger windows first.
VARIANTS: list[tuple[float, ...]] = [(), (0.7,), (0.5,), (0.5, 0.7), (0.7, 0.5), (0.35,), (0.35, 0.5),
                                     (0.5, 0.35), (0.35, 0.5, 0.7), (0.7, 0.5, 0.35)]


def main(argv: list[str]) -> int:
    manifests = [Path(a) for a in argv] or [SHARED / d / "MANIFEST.csv" for d in ("data", "data-extra")]
    model = Path(os.environ.get("GESTURE_SUPERVISOR_HAND_MODEL", SHARED / "models" / "hand_landmarker.task"))
    edge = HandLandmarkerEdge(model, HandsConfig(), RunMode.IMAGE)
    zoom_out = ZoomOut(model, HandsConfig())
    landmarks = LandmarkModel(model)
    missed: list[tuple[Sample, int, np.ndarray]] = []
    for sample, rotation, view in every_view(manifests):
        frame = Frame(view, 0.0, 0)
        whole = [whole_frame(frame.width, frame.height)]
        if not (edge.detect(frame) or zoom_out.find(frame)
                or find_in_windows(view, landmarks, whole, CloseUpParams())[0]):
            missed.append((sample, rotation, view))
    edge.close()
    zoom_out.close()
    print(f"frames without a hand: {len(missed)} ({Counter(s.label for s, _, _ in missed)})")
    gains: dict[tuple[float, ...], list[tuple[str, int]]] = {}
    for variant in VARIANTS:
        params = CloseUpParams(scan_sides=variant)
        rows = []
        for sample, _, view in missed:
            windows = scan_windows(view.shape[1], view.shape[0], params)
            hands = find_in_windows(view, landmarks, windows, params)[0]
            read = classify_hand(hands[0]).gesture.value if hands else "no_hand"
            rows.append((sample.source, look_gain(sample, read)))
        gains[variant] = rows
        print(f"  {variant}: gain {sum(g for _, g in rows)}")
    sources = sorted({s.source for s, _, _ in missed})

    def on(variant: tuple[float, ...], left_out: str, inside: bool) -> int:
        return sum(g for source, g in gains[variant] if (source == left_out) == inside)

    everywhere = max(VARIANTS, key=lambda v: sum(g for _, g in gains[v]))
    print(f"chosen on all sources: {everywhere}")
    held_out = 0
    for source in sources:
        chosen = max(VARIANTS, key=lambda v: on(v, source, False))  # first best: fewer windows
        held_out += (scored := on(chosen, source, True))
        shipped = on(everywhere, source, True)
        print(f"  left out {source}: chosen {chosen}, gain there {scored} (shipped: {shipped})")
    print(f"pooled held-out gain of the choice made on the other sources: {held_out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
