"""Two hands touching each other command nothing.

Hooked index fingers ("friends"), hands clasped, rubbed or counting on each other's fingers: each
hand can look like pointing or a fist to a one-hand classifier, and none is a command (an operator
commands with one hand held free). A hand *touches* another when a landmark of one lies within
``within_palms`` palm lengths of a landmark of the other: joint centres of touching fingers are
about a finger's thickness apart (0.15-0.2 palm lengths), and in a stream, on tracked crops, the
hooked index fingers of the development photos read 0.27-0.29 apart, so the border is 0.35; the
nearest free second hand in those photos is 0.41 away (an open palm beside the other, never
refused) and every other over 1.2. A second detection of the same hand (two looks finding it,
boxes overlapping by more than half) is not another hand. The classifier then
refuses the motion gestures of that hand, as for a hand on a face; stop is never refused.

Pure: the hands are the ones found in the same frame.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from supervisor.gestures.landmarks import HandLandmarks, Landmark

SAME_HAND_OVERLAP = 0.5  # boxes overlapping more than this (intersection over union): one hand


def _overlap(a: HandLandmarks, b: HandLandmarks) -> float:
    ax, ay, aw, ah = a.bbox_px()
    bx, by, bw, bh = b.bbox_px()
    iw = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    ih = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    inter = iw * ih
    union = aw * ah + bw * bh - inter
    return inter / union if union > 0 else 1.0


def touches_another_hand(hand: HandLandmarks, others: Sequence[HandLandmarks], *,
                         within_palms: float = 0.35) -> bool:
    """Whether ``hand`` touches one of ``others`` (see the module docstring)."""
    px = hand.image_px
    palm = float(np.linalg.norm(px[Landmark.MIDDLE_MCP] - px[Landmark.WRIST]))
    if palm <= 0.0:
        return False
    for other in others:
        if other is hand or _overlap(hand, other) > SAME_HAND_OVERLAP:
            continue
        gaps = np.linalg.norm(px[:, None, :] - other.image_px[None, :, :], axis=2)
        if float(gaps.min()) < within_palms * palm:
            return True
    return False
