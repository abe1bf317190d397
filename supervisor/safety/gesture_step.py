"""How long a gesture takes from being shown to being acted on: the real filter on a synthetic step.

A hand that was not in view appears at ``t = 0`` showing ``gesture`` with a fixed classifier
confidence, one frame every ``1 / frame_rate_hz``. Each frame goes through the real
:class:`~supervisor.smoothing.evidence_filter.EvidenceFilter` (as the pipeline runs it) and the
core's real :class:`~supervisor.core.observation.HoldTracker` (minimum confidence, hold time).
The answer is the capture time of the first frame on which the core would act, so it cannot
drift from the code: a threshold the filter never reaches, or a streak it never completes, gives
``None`` (never, within the horizon).
"""

from __future__ import annotations

from supervisor.config.gestures import GesturesConfig
from supervisor.config.perception import EvidenceFilterConfig
from supervisor.core.observation import HoldTracker
from supervisor.smoothing.evidence_filter import EvidenceFilter
from supervisor.vocabulary import Gesture, HandEvidence

# a clearly shown open palm reads 0.8-0.95 from the classifier (config/safety_design.py): the
# envelope takes the low end, so a palm that is seen at all is seen within the computed time
SHOWN_CONFIDENCE = 0.8
HORIZON_S = 10.0
# frames of "no hand" before the step, so the filter starts from its settled state
_SETTLE_FRAMES = 30


def time_to_act(
    gesture: Gesture,
    gestures: GesturesConfig,
    evidence: EvidenceFilterConfig,
    frame_rate_hz: float,
    *,
    confidence: float = SHOWN_CONFIDENCE,
    horizon_s: float = HORIZON_S,
) -> float | None:
    """Seconds from the first frame showing ``gesture`` to the frame the core acts on; ``None``:
    not within ``horizon_s`` (the gesture is unreachable at this confidence)."""
    period = 1.0 / frame_rate_hz
    filt = EvidenceFilter(evidence)
    holds = HoldTracker(gestures)
    for k in range(-_SETTLE_FRAMES, 0):
        filt.update(None, 0.0, k * period)
        holds.update(None, k * period)
    for k in range(int(horizon_s * frame_rate_hz) + 1):
        t = k * period
        out = filt.update(gesture, confidence, t)
        hand = None if out.gesture is None else HandEvidence(out.gesture, out.confidence)
        held = holds.update(hand, t)
        if held is not None and held.gesture is gesture and held.hold_elapsed(t):
            return t
    return None
