"""The per-track hand stage: the hands of a stream, tracked, smoothed, classified, and the operator.

::

    hands ─▶ track ids (CentroidTracker) ─▶ LandmarkSmoother ─▶ classify_hand ─▶ EvidenceFilter
          ─▶ DirectionTracker (pointing) ─▶ operator (OperatorSelector) ─▶ HandEvidence

Each track keeps its own filters; a live track whose hand was missed this frame coasts on its
evidence filter, so a single missed detection neither stops nor restarts anything. The operator
is the largest hand, kept while the loop says it is executing (``hold``). One exception, for
safety: a gesture mapped to ``estop`` is passed on from any hand in view when the operator's hand
shows none, so a bystander can stop the robot too. No model and no I/O: landmarks and capture
times in (only the stage timings read a clock).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

from supervisor.config.gestures import GesturesConfig
from supervisor.config.perception import PerceptionConfig
from supervisor.gestures.classifier import GestureResult, classify_hand
from supervisor.gestures.direction import DirectionTracker
from supervisor.gestures.face import FaceZone
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.perception.stage_timing import timed
from supervisor.smoothing.evidence_filter import EvidenceFilter, FilteredGesture
from supervisor.smoothing.landmark_filter import LandmarkSmoother
from supervisor.smoothing.tracking import CentroidTracker, OperatorSelector
from supervisor.vocabulary import Direction, Gesture, GestureAction, HandEvidence

Box = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class HandObservation:
    """One hand in one frame, after classification (and, in a stream, smoothing)."""

    landmarks: HandLandmarks
    result: GestureResult  # this frame's classifier answer
    track_id: int | None = None
    filtered: FilteredGesture | None = None  # None in observe(): no history
    direction_smoothed: Direction | None = None  # Direction after hysteresis (stream only)
    angle_smoothed: float | None = None  # newest pointing angle of this track (stream only)
    is_operator: bool = False
    # "second": the second look around a pose wrist; "zoom_out": the padded frame; "close_up": the
    # landmark model on the whole frame; "far": the hand landmarker on a tile of the frame
    look: str = "first"
    rereads: tuple[HandLandmarks, ...] = ()  # observe() only: the re-read look's reads of this hand

    @property
    def bbox(self) -> Box:
        return self.landmarks.bbox_px()


@dataclass(frozen=True, slots=True)
class HandsSeen:
    """What the hand stage made of one frame."""

    hands: tuple[HandObservation, ...]  # operator first, then largest first
    operator: HandEvidence | None  # what the core gets (a bystander's stop when the operator shows none)


@dataclass(slots=True)
class _HandTrack:
    smoother: LandmarkSmoother
    evidence: EvidenceFilter
    direction: DirectionTracker
    angle_deg: float | None = None
    last: HandObservation | None = None  # newest frame in which the hand was seen


class HandTracks:
    """The hands of a stream of frames (in capture order), one track each. Not thread-safe."""

    def __init__(self, cfg: PerceptionConfig, stop_gestures: frozenset[Gesture] = frozenset()) -> None:
        self._cfg = cfg
        self._stop_gestures = stop_gestures
        self._ids = CentroidTracker(cfg.tracking.max_match_distance, cfg.tracking.dropout_s)
        self._operator = OperatorSelector()
        self._tracks: dict[int, _HandTrack] = {}

    def update(
        self, hands: tuple[HandLandmarks, ...], looks: tuple[str, ...], faces: Sequence[FaceZone],
        t: float, *, hold: bool, timings: dict[str, float],
    ) -> HandsSeen:
        """Track, smooth and classify this frame's hands (captured at ``t``); choose the operator."""
        with timed(timings, "smoothing"):
            smoothed, look_of = self._smooth(hands, looks, t)
        with timed(timings, "classification"):
            observations = self._classify(smoothed, look_of, faces, t)
            coasting: dict[int, HandObservation] = {}
            for track_id, track in self._tracks.items():
                if track_id not in observations:
                    filtered = track.evidence.update(None, 0.0, t)
                    if track.last is not None:
                        coasting[track_id] = replace(track.last, filtered=filtered)
            areas = {k: o.landmarks.area_px() for k, o in observations.items()}
            operator = self._operator.choose(areas, self._ids.live_ids, hold=hold)
            ordered = tuple(
                with_operator(observations[k]) if k == operator else observations[k]
                for k in self._operator.order(areas, operator)
            )
        current = operator if operator is not None else self._operator.operator
        reported = None if current is None else observations.get(current) or coasting.get(current)
        bystander_stop = self._bystander_stop([*observations.values(), *coasting.values()], reported)
        return HandsSeen(ordered, _evidence_of(bystander_stop or reported))

    def _smooth(
        self, hands: tuple[HandLandmarks, ...], looks: tuple[str, ...], t: float
    ) -> tuple[dict[int, HandLandmarks], dict[int, str]]:
        ids = self._ids.update([_centroid(h) for h in hands], t)
        for closed in self._ids.closed:
            self._tracks.pop(closed, None)
        smoothed: dict[int, HandLandmarks] = {}
        look_of: dict[int, str] = {}
        for track_id, hand, look in zip(ids, hands, looks, strict=True):
            track = self._tracks.get(track_id) or self._new_track(track_id)
            smoothed[track_id] = track.smoother.update(hand, t)
            look_of[track_id] = look
        return smoothed, look_of

    def _classify(
        self, smoothed: dict[int, HandLandmarks], look_of: dict[int, str], faces: Sequence[FaceZone], t: float
    ) -> dict[int, HandObservation]:
        observations: dict[int, HandObservation] = {}
        hands = tuple(smoothed.values())
        for track_id, landmarks in smoothed.items():
            result = classify_hand(landmarks, faces=faces, other_hands=hands)
            track = self._tracks[track_id]
            filtered = track.evidence.update(result.gesture, result.confidence, t)
            if result.angle_deg is not None:
                track.direction.update(result.angle_deg)
                track.angle_deg = result.angle_deg
            elif filtered.gesture is not Gesture.POINTING:
                track.direction.reset()  # a new pointing starts from its own sector
                track.angle_deg = None
            # else: one frame without an angle inside a pointing: keep the last direction
            track.last = observations[track_id] = HandObservation(
                landmarks, result, track_id, filtered, track.direction.current, track.angle_deg,
                look=look_of[track_id],
            )
        return observations

    def _new_track(self, track_id: int) -> _HandTrack:
        cfg = self._cfg
        track = _HandTrack(
            LandmarkSmoother(cfg.landmark_filter, cfg.tracking.dropout_s),
            EvidenceFilter(cfg.evidence_filter),
            DirectionTracker(),
        )
        self._tracks[track_id] = track
        return track

    def _bystander_stop(
        self, hands: Iterable[HandObservation], operator: HandObservation | None
    ) -> HandObservation | None:
        """A non-operator hand showing a stop gesture, when the operator shows none."""
        def stopping(h: HandObservation | None) -> bool:
            return h is not None and h.filtered is not None and h.filtered.gesture in self._stop_gestures

        if not self._stop_gestures or stopping(operator):
            return None
        candidates = [h for h in hands if h is not operator and stopping(h)]
        return max(candidates, key=lambda h: h.filtered.confidence if h.filtered else 0.0, default=None)


def stop_gestures_of(gestures: GesturesConfig) -> frozenset[Gesture]:
    """The gestures bound to ``estop`` in the gesture map."""
    return frozenset(
        g for g in Gesture if (b := gestures.binding(g)) is not None and b.action is GestureAction.ESTOP
    )


def with_operator(obs: HandObservation) -> HandObservation:
    """``obs`` marked as the operator's hand."""
    return replace(obs, is_operator=True)


def _evidence_of(hand: HandObservation | None) -> HandEvidence | None:
    if hand is None or hand.filtered is None or hand.filtered.gesture is None:
        # The operator's hand is not seen this frame (or there is no operator).
        return None
    gesture = hand.filtered.gesture
    pointing = gesture is Gesture.POINTING
    return HandEvidence(
        gesture=gesture,
        confidence=hand.filtered.confidence,
        direction=hand.direction_smoothed if pointing else None,
        angle_deg=hand.angle_smoothed if pointing else None,
        handedness=hand.landmarks.handedness,
    )


def _centroid(hand: HandLandmarks) -> tuple[float, float]:
    # In image widths on both axes, so the match distance is isotropic.
    x = float(hand.image[:, 0].mean())
    y = float(hand.image[:, 1].mean()) * hand.image_height / hand.image_width
    return x, y
