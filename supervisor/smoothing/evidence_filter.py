"""Kalman filter over gesture class probabilities, so one bad frame neither starts nor stops (pure).

The state is a probability per gesture class plus one for *no hand*. Each frame's classifier
answer becomes a measurement vector (its confidence on its class, the rest on ``unknown``; a
frame without the hand is all *no hand*). A filterpy random-walk Kalman filter (process noise
``process_std² · dt``, so the response is set in seconds, not frames) blends them.

The reported gesture changes with hysteresis:

* a new gesture is reported only when its filtered probability reaches ``enter_threshold``
  **and** it was the classifier's answer in the last ``min_consistent_frames`` frames;
* the reported gesture is kept until its probability falls below ``exit_threshold`` or another
  gesture qualifies with a higher probability.

With the defaults at 30 fps a gesture needs 3 consistent frames (100 ms, inside the 150 ms the
open-palm e-stop allows), a single contrary frame moves a probability by about 0.35 and stops
nothing, and a single stray frame starts nothing (the consistency rule holds at any frame rate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from filterpy.kalman import KalmanFilter

from supervisor.config.perception import EvidenceFilterConfig
from supervisor.vocabulary import Gesture

FloatArray = npt.NDArray[np.float64]

CLASSES: tuple[Gesture, ...] = tuple(Gesture)
_ABSENT = len(CLASSES)  # index of the "no hand" state
_DIM = len(CLASSES) + 1
_UNKNOWN = CLASSES.index(Gesture.UNKNOWN)


@dataclass(frozen=True, slots=True)
class FilteredGesture:
    """What the evidence filter reports after one frame.

    ``gesture`` is ``None`` when no hand is (stably) seen; ``Gesture.UNKNOWN`` when a hand is seen
    but no gesture is stable. ``confidence`` is the filtered probability of ``gesture`` (of *no
    hand* when ``gesture`` is ``None``).
    """

    gesture: Gesture | None
    confidence: float
    probabilities: tuple[float, ...]  # per CLASSES, then "no hand"

    def probability(self, gesture: Gesture) -> float:
        return self.probabilities[CLASSES.index(gesture)]


def measurement_vector(gesture: Gesture | None, confidence: float) -> FloatArray:
    """One frame as a probability vector over CLASSES + "no hand"."""
    z = np.zeros(_DIM)
    if gesture is None:
        z[_ABSENT] = 1.0
        return z
    c = min(1.0, max(0.0, confidence))
    z[CLASSES.index(gesture)] += c
    z[_UNKNOWN] += 1.0 - c
    return z


_NOMINAL_DT = 1.0 / 30.0


def _steady_state_variance(cfg: EvidenceFilterConfig) -> float:
    """Posterior variance the filter settles to at 30 fps (a start without a first-frame jump)."""
    q, r = cfg.process_std**2 * _NOMINAL_DT, cfg.measurement_std**2
    prior = (q + float(np.sqrt(q * q + 4.0 * q * r))) / 2.0
    return prior - q


class EvidenceFilter:
    """Filtered gesture evidence for one tracked hand (pure; ``t`` from capture times)."""

    def __init__(self, cfg: EvidenceFilterConfig) -> None:
        self._cfg = cfg
        self._kf = KalmanFilter(dim_x=_DIM, dim_z=_DIM)
        self._kf.H = np.eye(_DIM)
        self._kf.F = np.eye(_DIM)
        self._kf.R = np.eye(_DIM) * cfg.measurement_std**2
        self.reset()

    def reset(self) -> None:
        """Back to "no hand" with no history."""
        self._kf.x = measurement_vector(None, 0.0)
        self._kf.P = np.eye(_DIM) * _steady_state_variance(self._cfg)
        self._last_t: float | None = None
        self._current: Gesture | None = None
        self._streak_gesture: Gesture | None = None
        self._streak = 0

    @property
    def current(self) -> Gesture | None:
        return self._current

    def update(self, gesture: Gesture | None, confidence: float, t: float) -> FilteredGesture:
        """Add one frame's classifier answer (``gesture=None``: the hand was not seen)."""
        dt = 0.0 if self._last_t is None else max(0.0, t - self._last_t)
        self._last_t = t
        self._kf.predict(Q=np.eye(_DIM) * self._cfg.process_std**2 * dt)
        self._kf.update(measurement_vector(gesture, confidence))
        p = np.clip(self._kf.x, 0.0, 1.0)
        total = float(p.sum())
        p = p / total if total > 0.0 else measurement_vector(None, 0.0)

        if gesture is not None and gesture == self._streak_gesture:
            self._streak += 1
        else:
            self._streak_gesture, self._streak = gesture, 1
        self._current = self._decide(p)

        if self._current is None:
            reported: Gesture | None = Gesture.UNKNOWN if p[_ABSENT] < 0.5 else None
        else:
            reported = self._current
        probability = p[_ABSENT] if reported is None else p[CLASSES.index(reported)]
        return FilteredGesture(reported, float(probability), tuple(float(v) for v in p))

    def _decide(self, p: FloatArray) -> Gesture | None:
        current = self._current
        kept = current
        if current is not None and p[CLASSES.index(current)] < self._cfg.exit_threshold:
            kept = None
        candidate = self._streak_gesture
        if (
            candidate is not None
            and candidate is not Gesture.UNKNOWN
            and candidate != kept
            and self._streak >= self._cfg.min_consistent_frames
            and p[CLASSES.index(candidate)] >= self._cfg.enter_threshold
            and (kept is None or p[CLASSES.index(candidate)] > p[CLASSES.index(kept)])
        ):
            return candidate
        return kept
