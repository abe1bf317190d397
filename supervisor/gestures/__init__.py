"""Rotation-invariant gesture classification from hand landmarks (pure: numpy only).

- :mod:`.landmarks`: :class:`HandLandmarks`, the input value the MediaPipe edge builds.
- :mod:`.features`: joint-angle finger curls and thumb reach, unchanged by rotation, scale and
  mirroring; the thumb and index directions in image terms.
- :mod:`.classifier`: :func:`classify_hand` → :class:`GestureResult` (gesture, confidence,
  pointing angle and sector).
- :mod:`.direction`: :class:`DirectionTracker`, the pointing sector with hysteresis.

Measured on the development photographs by ``scripts/evaluate_gestures.py``.
"""

from __future__ import annotations

from supervisor.gestures.classifier import ClassifierParams, GestureResult, classify_hand
from supervisor.gestures.direction import DirectionTracker
from supervisor.gestures.landmarks import HandLandmarks

__all__ = ["ClassifierParams", "DirectionTracker", "GestureResult", "HandLandmarks", "classify_hand"]
