"""A hand the classifier cannot read, read again: other crops of it, answered only if they agree.

The landmark model misplaces a finger on some crops of a hand and not on others: the index of a
pointing hand read curled, the thumb tip of a thumbs-up put on the fingers. MediaPipe's own
tracking would give the next frame's read on the crop the landmarks derive; a still has no next
frame. So a hand read ``unknown`` is read again (:mod:`supervisor.perception.reread`) on that
tracking crop and on the same crop mirrored (the model then sees the other hand's shape, a
different input for the same geometry), and each read is classified like the first.

The answer changes only when **every** re-read gives the same gesture: one re-read alone, or two
that disagree, leave ``unknown``. Unanimity is the rule because a re-read is a second chance at a
motion gesture, and false motion is the costlier error: on the development photos (leave one
source out, docs/recognition.md) any one of five re-reads taking over reads 4 more hard negatives
as motion, both of these two agreeing none. A stop read by both is a stop (the safe answer); a
hand touching a face or another hand is refused on each re-read as on the first.

Pure: the re-reads' results in, one result out.
"""

from __future__ import annotations

from collections.abc import Sequence

from supervisor.gestures.classifier import DEFAULT_PARAMS, ClassifierParams, GestureResult, classify_hand
from supervisor.gestures.face import FaceZone
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.vocabulary import Gesture

#: The re-reads a still makes of a hand (the tracking crop, and the same crop mirrored).
REREADS = 2


def agreed(first: GestureResult, rereads: Sequence[GestureResult]) -> GestureResult:
    """``first``, unless it is ``unknown`` and all of (at least :data:`REREADS`) ``rereads``
    give the same gesture: then the first re-read's result, at the lowest confidence of them."""
    if first.gesture is not Gesture.UNKNOWN or len(rereads) < REREADS:
        return first
    gesture = rereads[0].gesture
    if gesture is Gesture.UNKNOWN or any(r.gesture is not gesture for r in rereads):
        return first
    confidence = min(r.confidence for r in rereads)
    head = rereads[0]
    return GestureResult(gesture, confidence, head.angle_deg, head.direction, head.scores,
                         head.memberships, head.features, head.checked)


def classify_with_rereads(
    landmarks: HandLandmarks, rereads: Sequence[HandLandmarks], params: ClassifierParams = DEFAULT_PARAMS,
    faces: Sequence[FaceZone] = (), other_hands: Sequence[HandLandmarks] = (),
) -> GestureResult:
    """:func:`~supervisor.gestures.classifier.classify_hand` of ``landmarks``, then, when that is
    ``unknown`` for a hand it could measure, :func:`agreed` with its ``rereads`` classified alike."""
    first = classify_hand(landmarks, params, faces, other_hands)
    if first.gesture is not Gesture.UNKNOWN or first.features is None or not rereads:
        return first
    return agreed(first, [classify_hand(r, params, faces, other_hands) for r in rereads])
