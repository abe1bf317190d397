"""Rotation-invariant hand-shape classifier: landmarks in, gesture and a meaningful confidence out.

The safety policy decides the shape of every rule (docs/recognition.md): a missed stop is
the worst error, a hand wrongly read as a motion gesture (pointing, fist, thumbs up) the next, a
false stop only an annoyance. So the stop hand is defined broadly and the motion gestures
narrowly.

How it decides (every threshold is interpretable and listed in :class:`ClassifierParams`; the
features are described in :mod:`supervisor.gestures.features`):

1. Each finger gets a fuzzy *membership* in "extended" and in "folded" from its curl (the sum of
   its joint flexion angles in 3D): logistic steps below ``finger_extended_below_deg`` and above
   ``finger_folded_above_deg``. Between the two borders a finger is neither (a half-bent finger,
   as in an "O"), which makes every template score low.
2. The thumb likewise, from its *reach* (how far its tip sticks out beyond the index MCP across
   the palm, plus how far it is from the nearest finger joint): a folded thumb lies on the
   fingers or the palm, an extended one is out and free.
3. **Stop** (open palm) is four extended fingers with the thumb anywhere but *across the palm*:
   spread, or held alongside the index (fingers together, as most people make a stop sign and
   as signs draw it), palm or back of the hand, upright, tilted or hanging. Only a thumb folded
   across the palm (a "four", thumb tip beyond the index MCP towards the pinky by more than
   ``thumb_across_below`` palm lengths) is not a stop.
4. **Fist** is every finger folded and the thumb folded *onto the fingers* (its tip within
   ``fist_thumb_gap_max`` palm lengths of a finger joint): a thumb sticking out down or sideways
   (thumbs down) or a hand that is not closed (pinch, a hand round a cup) is not a fist.
5. **Thumbs up** compares the thumb's direction in the image with image up (within
   ``thumb_up_tolerance_deg``) *and* the knuckle line (pinky MCP → index MCP) with image up
   (within ``knuckle_up_tolerance_deg``): the folded fingers stack upright under the thumb. This
   is the one shape decision that depends on image orientation, on purpose: a thumbs-up turned
   upside down is a thumbs-down, and a thumb held sideways ("hitchhiker") turns the knuckles
   sideways too; both are ``unknown``.
6. **Pointing** is the index extended, the middle and ring fingers and the thumb folded, and the
   index not aimed at the camera (its image length at least ``index_in_plane_ratio`` palm
   lengths, else it has no image direction). The pointing index must also be *straight*
   (curl below ``pointing_index_straight_below_deg``, stricter than "extended"): an index
   half bent at its knuckle over a thumb held beside it (a "little bit" pinch) reads as
   pointing in a stream's tracked frames when only "extended" is asked. **Peace**: index and
   middle extended, ring and thumb folded. In both the pinky only has to be *not extended*:
   people leave it half bent beside the folded ring finger (in the ASL "D" the folded fingers
   round onto the thumb and the pinky curls only 110-120°, inside the band between the
   borders). The middle and ring fingers must still be folded (an index out beside a half-bent
   middle finger is a relaxed or "no" hand, not pointing), and a fist still needs every finger
   folded (half-bent fingers make the "O" hand).
7. A template's score is the product of the memberships it requires. The best template wins when
   its score is at least ``min_score``; otherwise the hand is ``unknown`` (OK sign, three,
   call-me, I-love-you, thumbs down, pinch, ...). Each extended/folded pair sums to at most 1
   (and "not extended" is 1 - "extended"), and any two templates require opposite states of at
   least one finger other than the pinky, so at most one template can score above 0.5: with
   ``min_score >= 0.5`` the decision never depends on a tie.
8. A hand on a face (a fingertip, the thumb tip or its centre inside a
   :class:`~supervisor.gestures.face.FaceZone` from the pose) is never a motion gesture: "shush",
   a finger on the chin, a fist against the cheek are ``unknown``. Nor is a hand touching another
   hand (:mod:`supervisor.gestures.contact`: hooked fingers, clasped hands). Stop is not vetoed.
9. A hand whose palm is shorter than ``min_palm_px`` pixels in the image is ``unknown``: the
   landmark model's answer for a hand that small is not reliable.
10. A fist or a peace the rules find is then put to a learned check of the whole shape
   (:mod:`supervisor.gestures.shape_check`): below ``shape_check_min`` it is ``unknown``. The
   check can only take those two answers away (an "O" hand read as a fist sends the robot home);
   it never makes a gesture and never touches stop.

Confidence is the winning template's score (for a checked fist or peace, the lower of it and the
check's probability): near 1 only when *every* requirement is clearly met, falling towards
``min_score`` as any nears a border. For ``unknown`` it is ``1 - best score``
(how clearly the hand is none of the five). Left and right hands are treated alike: nothing
depends on handedness, and every feature is unchanged by mirroring.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from supervisor.gestures.contact import touches_another_hand
from supervisor.gestures.direction import angular_distance_deg
from supervisor.gestures.face import FaceZone, touches_face
from supervisor.gestures.features import HandFeatures, compute_features
from supervisor.gestures.landmarks import HandLandmarks, Landmark
from supervisor.gestures.shape_check import ShapeCheck
from supervisor.gestures.shape_check_weights import SHIPPED_CHECKS
from supervisor.vocabulary import Direction, Gesture


class _Need(Enum):
    """What a template requires of one finger or the thumb."""

    EXTENDED = "extended"
    FOLDED = "folded"
    NOT_EXTENDED = "not extended"  # folded or half bent: the pinky of pointing and peace
    ANY = "any"  # the open palm's thumb: see ``thumb_not_across``


_EXT, _FOLD, _NOT_EXT, _ANY = _Need.EXTENDED, _Need.FOLDED, _Need.NOT_EXTENDED, _Need.ANY

# Required (index, middle, ring, pinky, thumb) states per gesture.
_TEMPLATES: dict[Gesture, tuple[_Need, _Need, _Need, _Need, _Need]] = {
    Gesture.OPEN_PALM: (_EXT, _EXT, _EXT, _EXT, _ANY),
    Gesture.FIST: (_FOLD, _FOLD, _FOLD, _FOLD, _FOLD),
    Gesture.THUMBS_UP: (_FOLD, _FOLD, _FOLD, _FOLD, _EXT),
    Gesture.POINTING: (_EXT, _FOLD, _FOLD, _NOT_EXT, _FOLD),
    Gesture.PEACE: (_EXT, _EXT, _FOLD, _NOT_EXT, _FOLD),
}


def _met(need: _Need, extended: float, folded: float) -> float:
    """How far one finger meets ``need``, from its memberships."""
    if need is _Need.EXTENDED:
        return extended
    if need is _Need.FOLDED:
        return folded
    if need is _Need.NOT_EXTENDED:
        return 1.0 - extended
    return 1.0


#: Gestures that move or reset the robot: refused on a hand touching a face.
MOTION_GESTURES = frozenset({Gesture.POINTING, Gesture.FIST, Gesture.THUMBS_UP})


@dataclass(frozen=True, slots=True)
class ClassifierParams:
    """Thresholds of the classifier: borders of logistic steps, each with a width.

    "Extended" and "folded" have separate borders with an ambiguous band between them, so a
    half-bent finger (an "O" shape) is neither and the hand ends up ``unknown``. Each pair
    satisfies extended + folded <= 1, so at most one template can score above 0.5.

    The defaults were set by hand from the geometry (a straight finger curls about 20-60°, a
    curled one 150-250°; a thumb lying on the fingers or the palm reaches below about 0.6 palm
    lengths, an extended one 0.75-1.8) and checked against the development photographs: there no
    extended finger curls more than 63° and no curled one less than 122° (but for a few pinkies
    left half bent beside pointing and peace, 110-120°: hence "not extended" there, step 6 of the
    module docstring), and the thumb reach of the five gestures leaves a gap between 0.64
    (folded) and 0.74 (extended), apart from detector failures. The borders sit in those gaps.

    Five borders are instead chosen from data by the policy's cost (``thumb_across_below``,
    ``fist_thumb_gap_max``, ``knuckle_up_tolerance_deg``, ``thumb_up_tolerance_deg``,
    ``index_in_plane_ratio``; :mod:`supervisor.evaluation.loso`, with the stop border then
    loosened within a false-stop budget): the defaults are that choice on both development sets,
    reproduced by ``gesture-supervisor evaluate ... --loso`` and checked by a test.
    """

    finger_extended_below_deg: float = 90.0  # curl below this: extended
    finger_folded_above_deg: float = 120.0  # curl above this: folded
    curl_width_deg: float = 7.0
    thumb_reach_extended: float = 0.70  # thumb_out + thumb_gap, palm lengths
    thumb_reach_folded: float = 0.65
    thumb_reach_width: float = 0.02
    thumb_across_below: float = -0.2  # open palm: thumb_out below this is across the palm
    thumb_across_width: float = 0.02
    fist_thumb_gap_max: float = 0.4  # fist: thumb tip this close to a finger joint, palm lengths
    fist_thumb_gap_width: float = 0.02
    thumb_up_tolerance_deg: float = 50.0  # from image vertical
    thumb_up_width_deg: float = 6.0
    knuckle_up_tolerance_deg: float = 40.0  # thumbs up: knuckle line from image vertical
    knuckle_up_width_deg: float = 4.0
    index_in_plane_ratio: float = 0.4  # pointing: index image length / palm image length
    index_in_plane_width: float = 0.06
    # Pointing: the index straight, not just extended. Straight fingers curl 20-60°; every
    # pointing index read right on the development photos curls at most 64°, the bent index
    # of a "little bit" pinch that VIDEO tracking read as pointing 83-85°.
    pointing_index_straight_below_deg: float = 75.0
    min_palm_px: float = 20.0  # smaller hands are unknown
    min_score: float = 0.5  # below: unknown (must be >= 0.5, see the module docstring)
    # A checked gesture (fist, peace) whose learned check is below this is unknown; 0: checks off
    # (as the check also caps the confidence, a value below min_score acts as min_score). 0.5 is
    # the logistic model's own border (its classes weighted equally), not a tuned value.
    shape_check_min: float = 0.5

    def __post_init__(self) -> None:
        if not 0.5 <= self.min_score <= 1.0:
            raise ValueError(f"ClassifierParams.min_score: expected 0.5..1, got {self.min_score}")
        if not 0.0 <= self.shape_check_min < 1.0:
            raise ValueError(f"ClassifierParams.shape_check_min: expected 0..<1, got {self.shape_check_min}")
        widths = ("curl_width_deg", "thumb_reach_width", "thumb_up_width_deg",
                  "index_in_plane_width", "thumb_across_width", "fist_thumb_gap_width",
                  "knuckle_up_width_deg")
        for name in widths:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"ClassifierParams.{name}: expected > 0")
        for low, high in (
            ("pointing_index_straight_below_deg", "finger_extended_below_deg"),
            ("finger_extended_below_deg", "finger_folded_above_deg"),
            ("thumb_reach_folded", "thumb_reach_extended"),
        ):
            if getattr(self, low) > getattr(self, high):
                raise ValueError(f"ClassifierParams.{low}: must not exceed {high}")


DEFAULT_PARAMS = ClassifierParams()


@dataclass(frozen=True, slots=True)
class Memberships:
    """Fuzzy states of index, middle, ring, pinky and thumb, and of the image directions."""

    extended: tuple[float, float, float, float, float]
    folded: tuple[float, float, float, float, float]
    thumb_up: float  # thumb and knuckle line both upright in the image
    index_in_plane: float
    index_straight: float  # pointing: the index straight (stricter than extended)
    thumb_not_across: float  # open palm: the thumb is not folded across the palm
    thumb_on_fingers: float  # fist: the thumb tip rests on the folded fingers


@dataclass(frozen=True, slots=True)
class GestureResult:
    """What the classifier makes of one hand.

    Attributes:
        gesture: the recognised gesture, ``UNKNOWN`` for any other shape.
        confidence: 0..1, see the module docstring.
        angle_deg: pointing only: index direction in the image, CCW from image right (N = 90).
        direction: pointing only: the 8-sector ``Direction`` of ``angle_deg`` (no hysteresis; see
            :class:`supervisor.gestures.direction.DirectionTracker` for streams).
        scores: every template's score, for diagnostics.
        memberships: fuzzy extended/folded state of every finger and the thumb direction.
        features: the measured geometry.
        checked: the learned check's probability when the rules' answer had one (a fist or peace;
            below ``shape_check_min`` the answer became ``unknown``), else None.
    """

    gesture: Gesture
    confidence: float
    angle_deg: float | None = None
    direction: Direction | None = None
    scores: tuple[tuple[Gesture, float], ...] = ()
    memberships: Memberships | None = None
    features: HandFeatures | None = None
    checked: float | None = None


def _logistic(x: float) -> float:
    if x >= 0:
        return 1.0 / (1.0 + math.exp(-x))
    e = math.exp(x)
    return e / (1.0 + e)


def memberships(features: HandFeatures, params: ClassifierParams = DEFAULT_PARAMS) -> Memberships:
    """Fuzzy "extended" and "folded" of every finger and the thumb, and "thumb up in the image"."""
    shape = features.shape
    width = params.curl_width_deg
    extended = [_logistic((params.finger_extended_below_deg - c) / width) for c in shape.curl_deg]
    folded = [_logistic((c - params.finger_folded_above_deg) / width) for c in shape.curl_deg]
    reach, reach_w = shape.thumb_reach, params.thumb_reach_width
    extended.append(_logistic((reach - params.thumb_reach_extended) / reach_w))
    folded.append(_logistic((params.thumb_reach_folded - reach) / reach_w))
    off_vertical = angular_distance_deg(features.thumb_angle_deg, 90.0)
    thumb_up = _logistic((params.thumb_up_tolerance_deg - off_vertical) / params.thumb_up_width_deg)
    knuckles_off = angular_distance_deg(features.knuckle_angle_deg, 90.0)
    thumb_up *= _logistic((params.knuckle_up_tolerance_deg - knuckles_off) / params.knuckle_up_width_deg)
    in_plane = _logistic(
        (features.index_length_ratio - params.index_in_plane_ratio) / params.index_in_plane_width
    )
    index_straight = _logistic((params.pointing_index_straight_below_deg - shape.curl_deg[0]) / width)
    return Memberships(
        extended=(extended[0], extended[1], extended[2], extended[3], extended[4]),
        folded=(folded[0], folded[1], folded[2], folded[3], folded[4]),
        thumb_up=thumb_up,
        index_in_plane=in_plane,
        index_straight=index_straight,
        thumb_not_across=_logistic(
            (shape.thumb_out - params.thumb_across_below) / params.thumb_across_width
        ),
        thumb_on_fingers=_logistic(
            (params.fist_thumb_gap_max - shape.thumb_gap) / params.fist_thumb_gap_width
        ),
    )


def classify_features(
    features: HandFeatures, params: ClassifierParams = DEFAULT_PARAMS, *, touching: bool = False,
    checks: Sequence[ShapeCheck] = SHIPPED_CHECKS,
) -> GestureResult:
    """Classify measured features (see the module docstring for the rule).

    ``touching``: the hand touches a face or another hand in the frame; motion gestures are
    refused. ``checks``: the learned checks of step 10 (the shipped ones; leave-one-source-out
    passes its own).
    """
    member = memberships(features, params)
    scores: list[tuple[Gesture, float]] = []
    for gesture, template in _TEMPLATES.items():
        score = 1.0
        for need, ext, fold in zip(template, member.extended, member.folded, strict=True):
            score *= _met(need, ext, fold)
        if gesture is Gesture.OPEN_PALM:
            score *= member.thumb_not_across
        elif gesture is Gesture.FIST:
            score *= member.thumb_on_fingers
        elif gesture is Gesture.THUMBS_UP:
            score *= member.thumb_up
        elif gesture is Gesture.POINTING:
            score *= member.index_in_plane * member.index_straight
        scores.append((gesture, score))
    best, best_score = max(scores, key=lambda item: item[1])
    checked = None
    if best_score >= params.min_score and params.shape_check_min > 0.0:
        check = next((c for c in checks if c.gesture is best), None)
        checked = None if check is None else check.probability(features.numbers)
    refused = checked is not None and checked < params.shape_check_min
    if checked is not None:  # as sure as the less sure of the two, so it falls where they part
        best_score = min(best_score, checked)
    gesture, confidence = best, best_score
    if best_score < params.min_score or (touching and best in MOTION_GESTURES) or refused:
        gesture, confidence = Gesture.UNKNOWN, 1.0 - best_score
    pointing = gesture is Gesture.POINTING
    angle = features.index_angle_deg if pointing else None
    return GestureResult(
        gesture=gesture,
        confidence=confidence,
        angle_deg=angle,
        direction=Direction.from_angle(angle) if angle is not None else None,
        scores=tuple(scores),
        memberships=member,
        features=features,
        checked=checked,
    )


def measure_hand(landmarks: HandLandmarks, params: ClassifierParams = DEFAULT_PARAMS) -> HandFeatures | None:
    """The hand's features, or ``None`` when it is too small to judge or degenerate."""
    px = landmarks.image_px
    palm_px = float(np.linalg.norm(px[Landmark.MIDDLE_MCP] - px[Landmark.WRIST]))
    if palm_px < params.min_palm_px:
        return None
    try:
        return compute_features(landmarks)
    except ValueError:
        return None


def classify_hand(
    landmarks: HandLandmarks,
    params: ClassifierParams = DEFAULT_PARAMS,
    faces: Sequence[FaceZone] = (),
    other_hands: Sequence[HandLandmarks] = (),
) -> GestureResult:
    """Classify one hand.

    Args:
        landmarks: one detected hand (image and world landmarks).
        params: thresholds; the defaults are the measured ones.
        faces: the faces in the same frame (from the pose); a hand touching one is never a
            motion gesture.
        other_hands: the other hands in the same frame (it may be among them); likewise.

    Returns:
        The gesture, its confidence and, for pointing, the angle and the 8-sector direction. A
        hand too small to judge or with degenerate landmarks (no palm to measure against) is
        ``unknown`` with confidence 0 and no features: never an error, never a command.
    """
    features = measure_hand(landmarks, params)
    if features is None:
        return GestureResult(Gesture.UNKNOWN, 0.0)
    touching = touches_face(landmarks, faces) or touches_another_hand(landmarks, other_hands)
    return classify_features(features, params, touching=touching)
