"""A learned second opinion on a rule's fist or peace: the hand's whole shape, not five memberships.

The rules of :mod:`supervisor.gestures.classifier` decide from five numbers per finger and the
thumb; the shapes they cannot tell apart from a fist are hands *almost* closed: the "O" (fingertips
round onto the thumb tip, a hole in the middle), the OK sign, hooked index fingers. Read as a fist
they send the robot home: false motion. Likewise a "three" or two fingers held together read as
peace. A :class:`ShapeCheck` is a logistic regression over :func:`shape_numbers` (every joint angle,
the fingertips' distances to each other, to the wrist and to the thumb tip, their place in the palm
frame; in the image and the world landmarks), trained only on the hands the rules call that
gesture or that are labelled it: it answers "is this candidate really a fist?". Below
:attr:`~supervisor.gestures.classifier.ClassifierParams.shape_check_min` the rule's answer becomes
``unknown``. It can only take a fist or a peace away, never make one, and it never touches stop.

Why learned here and not a rule: the difference between an "O" and a fist with the thumb on the
index lies in how a dozen distances combine, which no one border captures (the hand-written "hole"
rules tried cost 4-13 true fists per 4-8 "O" hands caught). The gesture, the pool it is trained on
and its cost are fixed by the policy; only the weights come from data, chosen under leave-one-
source-out (:mod:`supervisor.evaluation.shape_training`, docs/recognition.md). For pointing and
thumbs up a check made the held-out figure worse or had nothing to learn from (no negative reads as
thumbs up), so they have none.

Every number is unchanged by rotating, scaling or mirroring the hand (angles and distances in palm
lengths; the palm-frame axes follow the hand), so a check keeps the classifier's invariances.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from supervisor.gestures.landmarks import FloatArray, Landmark
from supervisor.vocabulary import Gesture

_CHAINS = (
    (Landmark.THUMB_CMC, Landmark.THUMB_MCP, Landmark.THUMB_IP, Landmark.THUMB_TIP),
    (Landmark.INDEX_MCP, Landmark.INDEX_PIP, Landmark.INDEX_DIP, Landmark.INDEX_TIP),
    (Landmark.MIDDLE_MCP, Landmark.MIDDLE_PIP, Landmark.MIDDLE_DIP, Landmark.MIDDLE_TIP),
    (Landmark.RING_MCP, Landmark.RING_PIP, Landmark.RING_DIP, Landmark.RING_TIP),
    (Landmark.PINKY_MCP, Landmark.PINKY_PIP, Landmark.PINKY_DIP, Landmark.PINKY_TIP),
)
_TIPS = tuple(chain[3] for chain in _CHAINS)
NUMBERS_PER_SET = 44  # 15 joint angles, 10 tip pairs, 5 tips to wrist, 4 thumb to fingers, 10 palm frame


def _angle_rad(a: FloatArray, b: FloatArray) -> float:
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na < 1e-9 or nb < 1e-9:
        return 0.0
    return math.acos(max(-1.0, min(1.0, float(np.dot(a, b)) / (na * nb))))


def shape_numbers_of(points: FloatArray) -> tuple[float, ...]:
    """The :data:`NUMBERS_PER_SET` invariant numbers of one (21, 3) landmark set.

    Raises:
        ValueError: the palm is degenerate (wrist on the middle MCP, index MCP on the pinky MCP).
    """
    p = points - points[Landmark.WRIST]
    palm = float(np.linalg.norm(p[Landmark.MIDDLE_MCP]))
    if palm < 1e-9:
        raise ValueError("shape_numbers: degenerate hand (wrist and middle MCP coincide)")
    p = p / palm
    out: list[float] = []
    for chain in _CHAINS:  # flexion at each joint, radians
        previous = p[chain[0]]
        for a, b in itertools.pairwise(chain):
            segment = p[b] - p[a]
            out.append(_angle_rad(previous, segment))
            previous = segment
    out.extend(float(np.linalg.norm(p[a] - p[b])) for i, a in enumerate(_TIPS) for b in _TIPS[i + 1:])
    out.extend(float(np.linalg.norm(p[t])) for t in _TIPS)
    thumb = p[Landmark.THUMB_TIP]
    out.extend(min(float(np.linalg.norm(thumb - p[j])) for j in chain) for chain in _CHAINS[1:])
    along = p[Landmark.MIDDLE_MCP]  # unit length after the scaling
    across = p[Landmark.INDEX_MCP] - p[Landmark.PINKY_MCP]
    across = across - float(np.dot(across, along)) * along
    norm = float(np.linalg.norm(across))
    if norm < 1e-9:
        raise ValueError("shape_numbers: degenerate hand (index and pinky MCP coincide)")
    across = across / norm
    for t in _TIPS:
        v = p[t] - p[Landmark.INDEX_MCP]
        out.extend((float(np.dot(v, across)), float(np.dot(v, along))))
    return tuple(out)


def shape_numbers(image_px3: FloatArray, world: FloatArray) -> tuple[float, ...]:
    """The numbers a check reads: :func:`shape_numbers_of` the pixel-scaled image landmarks, then
    of the world landmarks (the two disagree on different hands, so both help)."""
    return shape_numbers_of(image_px3) + shape_numbers_of(world)


@dataclass(frozen=True, slots=True)
class ShapeCheck:
    """``P(the hand really is gesture | shape numbers)``: standardise, then a logistic model."""

    gesture: Gesture
    mean: tuple[float, ...]
    scale: tuple[float, ...]
    weights: tuple[float, ...]
    bias: float

    def __post_init__(self) -> None:
        n = 2 * NUMBERS_PER_SET
        if not len(self.mean) == len(self.scale) == len(self.weights) == n:
            raise ValueError(f"ShapeCheck({self.gesture.value}): expected {n} means, scales and weights")
        if any(s <= 0.0 for s in self.scale):
            raise ValueError(f"ShapeCheck({self.gesture.value}): scales must be > 0")

    def probability(self, numbers: Sequence[float]) -> float:
        z = (np.asarray(numbers) - np.asarray(self.mean)) / np.asarray(self.scale)
        logit = float(np.dot(z, np.asarray(self.weights))) + self.bias
        if logit >= 0:
            return 1.0 / (1.0 + math.exp(-logit))
        e = math.exp(logit)
        return e / (1.0 + e)


#: The gestures that have a check (see the module docstring for why only these).
CHECKED_GESTURES = (Gesture.FIST, Gesture.PEACE)
