"""Drawing perception results and the core's decision onto frames (``replay --annotate``).

Draws every hand's landmarks (operator in green, others grey) with its smoothed gesture,
confidence and pointing direction (an arrow along the pointing angle), every person's box with
distance and zone, and a status bar with state, command and speed scale. Setup and offline use
only; never in the control tick.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from mediapipe.tasks.python import vision

from supervisor.perception.frames import ImageBGR
from supervisor.perception.hand_tracks import HandObservation
from supervisor.perception.pipeline import PerceptionResult, PersonReading
from supervisor.vocabulary import MotionCommand, State

_HAND_EDGES = tuple((c.start, c.end) for c in vision.HandLandmarksConnections.HAND_CONNECTIONS)
_GREEN = (60, 200, 60)
_GREY = (170, 170, 170)
_RED = (40, 40, 230)
_AMBER = (0, 170, 255)
_WHITE = (255, 255, 255)
_ZONE_COLOURS = {"protective": _RED, "warning": _AMBER, "clear": _GREEN}
_STATE_COLOURS = {State.ESTOP: _RED, State.EXECUTING: _GREEN, State.HOME: _GREEN, State.CONFIRMING: _AMBER}
_FONT = cv2.FONT_HERSHEY_SIMPLEX


Colour = tuple[int, int, int]


def _label(img: ImageBGR, text: str, org: tuple[int, int], colour: Colour, scale: float) -> None:
    thickness = max(1, round(scale * 2))
    (w, h), base = cv2.getTextSize(text, _FONT, scale, thickness)
    x, y = org
    cv2.rectangle(img, (x, y - h - base), (x + w, y + base), (0, 0, 0), -1)
    cv2.putText(img, text, (x, y), _FONT, scale, colour, thickness, cv2.LINE_AA)


def _draw_hand(img: ImageBGR, hand: HandObservation, scale: float) -> None:
    colour = _GREEN if hand.is_operator else _GREY
    pts = [(round(x), round(y)) for x, y in hand.landmarks.image_px]
    for a, b in _HAND_EDGES:
        cv2.line(img, pts[a], pts[b], colour, max(1, round(2 * scale)), cv2.LINE_AA)
    for p in pts:
        cv2.circle(img, p, max(2, round(3 * scale)), _WHITE, -1, cv2.LINE_AA)
    filtered = hand.filtered
    gesture = filtered.gesture.value if filtered and filtered.gesture else hand.result.gesture.value
    confidence = filtered.confidence if filtered else hand.result.confidence
    text = f"{gesture} {confidence:.2f}"
    if hand.direction_smoothed is not None and gesture == "pointing":
        text += f" {hand.direction_smoothed.value}"
    if hand.result.angle_deg is not None and gesture == "pointing":
        wrist = np.array(pts[0], dtype=float)
        angle = math.radians(hand.result.angle_deg)
        length = 60.0 * scale
        tip = wrist + length * np.array([math.cos(angle), -math.sin(angle)])  # image y points down
        cv2.arrowedLine(img, pts[0], (round(tip[0]), round(tip[1])), _AMBER, max(2, round(3 * scale)))
    x, y, _, _ = hand.bbox
    _label(img, text, (round(x), max(15, round(y) - 6)), colour, 0.5 * scale)


def _draw_person(img: ImageBGR, person: PersonReading, scale: float) -> None:
    x, y, w, h = (round(v) for v in person.bbox)
    zone = person.zone.value if person.zone is not None else "protective"
    colour = _ZONE_COLOURS.get(zone, _RED)
    cv2.rectangle(img, (x, y), (x + w, y + h), colour, max(1, round(2 * scale)))
    estimate = person.estimate
    text = "unranged" if estimate is None else f"{estimate.distance_m:.2f} m +-{estimate.sigma_m:.2f} {zone}"
    _label(img, text, (x, max(15, y + h - 4)), colour, 0.5 * scale)


def annotate(
    image: ImageBGR,
    result: PerceptionResult,
    state: State | None,
    command: MotionCommand | None,
) -> ImageBGR:
    """A copy of ``image`` with the result and the decision drawn on it."""
    img = image.copy()
    scale = max(0.6, img.shape[1] / 960.0)
    for person in result.persons:
        _draw_person(img, person, scale)
    for hand in result.hands:
        _draw_hand(img, hand, scale)
    parts = [f"t={result.t_capture:6.2f}s"]
    if state is not None:
        parts.append(f"state {state.value}")
    if command is not None:
        cmd = f"cmd {command.action.value}"
        if command.direction is not None:
            cmd += f" {command.direction.value}"
        if command.is_motion:
            cmd += f" v={command.linear:+.2f} w={command.angular:+.2f} x{command.speed_scale:.2f}"
        if command.cause:
            cmd += f" ({command.cause})"
        parts.append(cmd)
    colour = _STATE_COLOURS.get(state, _WHITE) if state is not None else _WHITE
    _label(img, "  ".join(parts), (8, round(24 * scale)), colour, 0.6 * scale)
    return img
