"""The perception pipeline: one frame in, the evidence the core consumes out.

::

    Frame ─▶ HandLandmarker ─▶ track ids ─▶ LandmarkSmoother ─▶ classify_hand ─▶ EvidenceFilter ─┐
          └▶ PoseLandmarker ─▶ observe_person (distance) ─▶ DistanceTracker ────────────────────┤
                                                                            EvidenceSample ◀──┘

``evidence_t`` of the sample is the frame's capture time. The pose model runs on its own thread
(:class:`~supervisor.perception.newest_frame_worker.NewestFrameWorker`, ``perception.pose.concurrent``)
while the hand model runs on the caller's: the sample waits up to ``perception.pose.max_wait_s``
after the hands for the pose of its own frame. A pose that cannot keep up is thereby run on
every second (third, ...) frame, and the persons of the sample come from the newest frame it
finished: ``persons_t`` is that frame's capture time, which the core judges for staleness like
``evidence_t``. Until the first pose result, ``persons_t`` is ``-inf`` (infinitely old, never
"nobody there").

Between the hand and pose results and tracking, when the pose of the *same* frame shows a wrist
with no hand found near it, :mod:`~supervisor.perception.second_look` looks again in a crop
around that wrist (only then), and when no look found any hand at all,
:mod:`~supervisor.perception.zoom_out` looks at the frame padded on every side (a hand too close
to the camera fills or leaves the frame, and the palm detector misses it), and when that finds
none either, :mod:`~supervisor.perception.close_up` gives the whole frame to the hand landmark
model without its palm detector. The faces of the
newest pose go to the classifier, so a hand on a face is never a motion gesture
(:mod:`supervisor.gestures.face`). The operator's hand is chosen by
:class:`~supervisor.smoothing.tracking.OperatorSelector` (largest hand; kept while the loop says
it is executing, ``hold=True``). One exception, for safety: a gesture mapped to ``estop`` (open
palm by default) is passed on from any hand in view when the operator's hand shows none, so a
bystander can stop the robot too. Every person in view goes into the sample, not only the
operator. A person the pose model found but whose distance could not be measured at all is
reported at distance 0 (inside the protective zone): an unranged person must not count as
nobody.

:meth:`PerceptionPipeline.observe` is the unsmoothed per-frame view (``detect`` uses it);
:meth:`PerceptionPipeline.process` adds tracking and smoothing (``replay``, the daemon).
Both raise :class:`~supervisor.errors.ModelError` when MediaPipe fails; the camera
evidence source turns that into the ``perception_error`` fault.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

from supervisor.config.gestures import GesturesConfig
from supervisor.config.perception import PerceptionConfig
from supervisor.config.proximity import ProximityConfig
from supervisor.core.zones import Zone, ZoneDistances, separation_distances, zone_of
from supervisor.errors import ModelError
from supervisor.gestures.classifier import GestureResult, classify_hand
from supervisor.gestures.direction import DirectionTracker
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.perception.close_up import CloseUp
from supervisor.perception.faces import face_zones
from supervisor.perception.frames import Frame
from supervisor.perception.landmarkers import HandLandmarkerEdge, PoseLandmarkerEdge, RunMode
from supervisor.perception.models import ModelKind, resolve_model
from supervisor.perception.newest_frame_worker import NewestFrameWorker, WorkerStats
from supervisor.perception.second_look import SecondLook
from supervisor.perception.zoom_out import ZoomOut
from supervisor.proximity.camera import CameraGeometry
from supervisor.proximity.distance import DistanceEstimate
from supervisor.proximity.landmarks import PoseLandmarks
from supervisor.proximity.people import observe_person
from supervisor.proximity.tracker import DistanceTracker, PersonObservation, TrackedPerson
from supervisor.smoothing.evidence_filter import EvidenceFilter, FilteredGesture
from supervisor.smoothing.landmark_filter import LandmarkSmoother
from supervisor.smoothing.tracking import CentroidTracker, OperatorSelector
from supervisor.vocabulary import (
    Direction,
    EvidenceSample,
    Gesture,
    GestureAction,
    HandEvidence,
    PersonEvidence,
)

Box = tuple[float, float, float, float]
_log = logging.getLogger(__name__)
# Offline callers (observe, replay, bench) wait for each frame's own pose; this only ends a hang.
WAIT_FOR_OWN_POSE_S = 30.0
#: In a stream, after a second look that found nothing, the next waits this long (capture time).
SECOND_LOOK_BACKOFF_S = 0.25
#: The same for the zoom-out look (a frame with no hand in view would otherwise pay for it every time).
ZOOM_OUT_BACKOFF_S = 0.25
#: The same for the close-up look.
CLOSE_UP_BACKOFF_S = 0.25
#: Scan windows a close-up look tries per frame in a stream (a full scan takes several looks).
CLOSE_UP_SCAN_PER_LOOK = 2


@dataclass(frozen=True, slots=True)
class HandObservation:
    """One hand in one frame, after classification (and, in ``process``, smoothing)."""

    landmarks: HandLandmarks
    result: GestureResult  # this frame's classifier answer
    track_id: int | None = None
    filtered: FilteredGesture | None = None  # None in observe(): no history
    direction_smoothed: Direction | None = None  # Direction after hysteresis (process only)
    angle_smoothed: float | None = None  # newest pointing angle of this track (process only)
    is_operator: bool = False
    # "second": the second look around a pose wrist; "zoom_out": the padded frame; "close_up": the
    # landmark model on the whole frame
    look: str = "first"

    @property
    def bbox(self) -> Box:
        return self.landmarks.bbox_px()


@dataclass(frozen=True, slots=True)
class PersonReading:
    """One person in one frame; ``observation`` is ``None`` when they could not be ranged."""

    pose: PoseLandmarks
    observation: PersonObservation | None
    zone: Zone | None

    @property
    def estimate(self) -> DistanceEstimate | None:
        return None if self.observation is None else self.observation.estimate

    @property
    def score(self) -> float:
        if self.observation is not None:
            return self.observation.score
        return sum(self.pose.visibility) / len(self.pose.visibility)

    @property
    def bbox(self) -> Box:
        return self.pose.bbox_px() if self.observation is None else self.observation.bbox


@dataclass(frozen=True, slots=True)
class PerceptionResult:
    """Everything the pipeline saw in one frame."""

    frame_index: int
    t_capture: float
    hands: tuple[HandObservation, ...]  # operator first, then largest first
    persons: tuple[PersonReading, ...]
    tracked_persons: tuple[TrackedPerson, ...] = ()
    sample: EvidenceSample | None = None  # process() only
    timings_s: dict[str, float] = field(default_factory=dict)
    persons_t: float = -math.inf  # capture time of the frame ``persons`` come from
    pose_frame_index: int | None = None  # the frame whose pose was new in this result, if any

    @property
    def operator(self) -> HandObservation | None:
        return next((h for h in self.hands if h.is_operator), None)


@dataclass(frozen=True, slots=True)
class _PoseReadout:
    """The pose model's answer for one frame, ranged (made on the pose worker's thread)."""

    persons: tuple[PersonReading, ...]
    pose_s: float  # inference
    distance_s: float  # ranging


@dataclass(slots=True)
class _HandTrack:
    smoother: LandmarkSmoother
    evidence: EvidenceFilter
    direction: DirectionTracker
    angle_deg: float | None = None
    last: HandObservation | None = None  # newest frame in which the hand was seen


@contextmanager
def _failures_as_model_error(frame: Frame) -> Iterator[None]:
    try:
        yield
    except ModelError:
        raise
    except Exception as exc:  # a bug in a pure stage must stop the robot, not crash the edge
        _log.exception("perception failed on frame %d", frame.index)
        raise ModelError(f"perception failed on frame {frame.index}: {exc!r}") from exc


@contextmanager
def _timed(timings: dict[str, float], stage: str) -> Iterator[None]:
    start = time.perf_counter()
    try:
        yield
    finally:
        timings[stage] = timings.get(stage, 0.0) + time.perf_counter() - start


class PerceptionPipeline:
    """Hands and people from frames, smoothed into evidence. Not thread-safe: one caller."""

    def __init__(
        self,
        perception: PerceptionConfig,
        proximity: ProximityConfig,
        *,
        hand_model: Path,
        pose_model: Path | None,
        mode: RunMode = RunMode.VIDEO,
        stop_gestures: frozenset[Gesture] = frozenset(),
    ) -> None:
        """Load the landmarkers (setup-path).

        ``stop_gestures`` (the gestures mapped to ``estop``, see :func:`stop_gestures_of`) are
        passed on from *any* hand in view, not only the operator's: anyone may stop the robot.

        Raises:
            ModelError: a model cannot be loaded.
        """
        self._cfg = perception
        self._proximity = proximity
        self.mode = mode
        self._stop_gestures = stop_gestures
        self._hands = HandLandmarkerEdge(hand_model, perception.hands, mode)
        self._pose: PoseLandmarkerEdge | None = None
        self._second_look: SecondLook | None = None
        self._zoom_out: ZoomOut | None = None
        self._close_up: CloseUp | None = None
        try:
            if pose_model is not None and perception.pose.enabled:
                self._pose = PoseLandmarkerEdge(pose_model, perception.pose, mode)
                if perception.hands.second_look:
                    backoff = SECOND_LOOK_BACKOFF_S if mode is RunMode.VIDEO else 0.0
                    self._second_look = SecondLook(hand_model, perception.hands, backoff_s=backoff, mode=mode)
            if perception.hands.zoom_out:
                backoff = ZOOM_OUT_BACKOFF_S if mode is RunMode.VIDEO else 0.0
                self._zoom_out = ZoomOut(hand_model, perception.hands, backoff_s=backoff)
            if perception.hands.close_up:
                backoff = CLOSE_UP_BACKOFF_S if mode is RunMode.VIDEO else 0.0
                per_look = CLOSE_UP_SCAN_PER_LOOK if mode is RunMode.VIDEO else None
                self._close_up = CloseUp(
                    hand_model, perception.hands, backoff_s=backoff, scan_per_look=per_look
                )
        except BaseException:  # the extra looks load last: nothing else to release
            self._hands.close()
            if self._pose is not None:
                self._pose.close()
            if self._second_look is not None:
                self._second_look.close()
            if self._zoom_out is not None:
                self._zoom_out.close()
            raise
        self._camera = CameraGeometry.from_config(proximity.camera)
        self._pose_worker: NewestFrameWorker[_PoseReadout] | None = None
        if self._pose is not None and perception.pose.concurrent:
            self._pose_worker = NewestFrameWorker("pose", self._read_pose)
        # persons of the newest pose result, reused until the next one arrives
        self._persons: tuple[PersonReading, ...] = ()
        self._tracked: tuple[TrackedPerson, ...] = ()
        self._person_evidence: tuple[PersonEvidence, ...] = ()
        # None: no pose model, the persons (none) are as new as the hands
        self._persons_t: float | None = -math.inf if self._pose is not None else None
        self.zones: ZoneDistances = separation_distances(proximity)
        tracking = perception.tracking
        self._hand_ids = CentroidTracker(tracking.max_match_distance, tracking.dropout_s)
        self._operator = OperatorSelector()
        self._tracks: dict[int, _HandTrack] = {}
        self._people = DistanceTracker(proximity.tracking)

    @classmethod
    def from_config(
        cls,
        perception: PerceptionConfig,
        proximity: ProximityConfig,
        mode: RunMode = RunMode.VIDEO,
        gestures: GesturesConfig | None = None,
    ) -> PerceptionPipeline:
        """Resolve and verify the model files, then load them (``gestures``: see ``stop_gestures``).

        Raises:
            ModelError: a model is missing (the message says how to get it), fails its SHA-256
                check, or MediaPipe cannot load it.
        """
        hand = resolve_model(ModelKind.HAND, perception.models).path
        pose = resolve_model(ModelKind.POSE, perception.models).path if perception.pose.enabled else None
        stops = stop_gestures_of(gestures) if gestures is not None else frozenset()
        return cls(perception, proximity, hand_model=hand, pose_model=pose, mode=mode, stop_gestures=stops)

    @property
    def has_second_look(self) -> bool:
        return self._second_look is not None

    @property
    def has_zoom_out(self) -> bool:
        return self._zoom_out is not None

    @property
    def has_close_up(self) -> bool:
        return self._close_up is not None

    def pose_worker_stats(self) -> WorkerStats | None:
        """Counters of the pose thread (``None`` when pose runs inline or is disabled)."""
        return None if self._pose_worker is None else self._pose_worker.stats()

    def close(self) -> None:
        """Stop the pose thread, release the landmarkers. Safe to call twice."""
        stopped = self._pose_worker is None or self._pose_worker.close()
        self._hands.close()
        if self._second_look is not None:
            self._second_look.close()
        if self._zoom_out is not None:
            self._zoom_out.close()
        if self._pose is not None and stopped:  # a pose call stuck in native code keeps its model
            self._pose.close()

    def __enter__(self) -> PerceptionPipeline:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- per frame -------------------------------------------------------------------------

    def _read_pose(self, frame: Frame) -> _PoseReadout:
        """Pose inference and ranging of one frame (on the pose thread when concurrent)."""
        assert self._pose is not None
        start = time.perf_counter()
        poses = self._pose.detect(frame)
        inferred = time.perf_counter()
        readings = []
        for pose in poses:
            obs = observe_person(pose, self._camera, self._proximity)
            zone = None if obs is None else zone_of(obs.estimate.distance_m, self.zones)
            readings.append(PersonReading(pose, obs, zone))
        return _PoseReadout(tuple(readings), inferred - start, time.perf_counter() - inferred)

    def _start_pose(self, frame: Frame) -> int | None:
        """Hand ``frame`` to the pose thread; its ticket (``None`` when pose runs inline)."""
        return None if self._pose_worker is None else self._pose_worker.submit(frame)

    def _finish_pose(
        self, frame: Frame, ticket: int | None, wait_s: float, timings: dict[str, float]
    ) -> tuple[_PoseReadout, float, int] | None:
        """The newest pose result not used before (readout, its capture time, its frame index),
        waiting up to ``wait_s`` for ``frame``'s own; ``None`` when none is new.

        Raises:
            ModelError: the pose model (or ranging) failed on the frame of the result.
        """
        if self._pose is None:
            return None
        if self._pose_worker is None or ticket is None:
            readout = self._read_pose(frame)
            t, index = frame.t_capture, frame.index
        else:
            with _timed(timings, "pose_wait"):
                done = self._pose_worker.collect(ticket, wait_s)
            if done is None:
                return None
            if done.error is not None:
                if isinstance(done.error, ModelError):
                    raise done.error
                raise ModelError(f"pose failed on frame {done.frame_index}: {done.error!r}") from done.error
            assert done.value is not None
            readout, t, index = done.value, done.t_capture, done.frame_index
        timings["pose"] = readout.pose_s
        timings["distance"] = readout.distance_s
        return readout, t, index

    def _look_again(
        self, frame: Frame, hands: tuple[HandLandmarks, ...], persons: tuple[PersonReading, ...],
        timings: dict[str, float],
    ) -> tuple[tuple[HandLandmarks, ...], tuple[str, ...]]:
        """All hands (the second look's appended, else the zoom-out's or close-up's) and their looks."""
        poses = [p.pose for p in persons]
        looks = ("first",) * len(hands)
        if self._second_look is not None:
            with _timed(timings, "second_look"):
                found = self._second_look.find(frame, hands, poses)
            hands, looks = (*hands, *found), (*looks, *("second",) * len(found))
        if self._zoom_out is not None and self._zoom_out.due(frame, hands):
            with _timed(timings, "zoom_out"):
                found = self._zoom_out.find(frame)
            hands, looks = found, ("zoom_out",) * len(found)
        if self._close_up is not None and self._close_up.due(frame, hands):
            with _timed(timings, "close_up"):
                found = self._close_up.find(frame)
            hands, looks = found, ("close_up",) * len(found)
        return hands, looks

    def observe(self, frame: Frame) -> PerceptionResult:
        """Raw per-frame view: every hand classified on its own, every person ranged on their own.

        Raises:
            ModelError: MediaPipe or a later stage failed on this frame (see :meth:`process`).
        """
        with _failures_as_model_error(frame):
            return self._observe(frame)

    def _observe(self, frame: Frame) -> PerceptionResult:
        timings: dict[str, float] = {}
        ticket = self._start_pose(frame)
        with _timed(timings, "hand"):
            hands = self._hands.detect(frame)
        pose = self._finish_pose(frame, ticket, WAIT_FOR_OWN_POSE_S, timings)
        if self._pose is not None and pose is None:
            raise ModelError(f"pose gave no result for frame {frame.index} within {WAIT_FOR_OWN_POSE_S} s")
        persons = () if pose is None else pose[0].persons
        hands, looks = self._look_again(frame, hands, persons, timings)
        faces = face_zones([p.pose for p in persons])
        with _timed(timings, "classification"):
            observed = [
                HandObservation(h, classify_hand(h, faces=faces), look=look)
                for h, look in zip(hands, looks, strict=True)
            ]
        # Operator rule without history: the largest hand first.
        observed.sort(key=lambda o: -o.landmarks.area_px())
        if observed:
            observed[0] = _with_operator(observed[0])
        return PerceptionResult(frame.index, frame.t_capture, tuple(observed), persons, timings_s=timings)

    def process(
        self, frame: Frame, *, hold: bool = False, pose_wait_s: float | None = None
    ) -> PerceptionResult:
        """Full pipeline on one frame of a stream (frames in capture order).

        Args:
            frame: the newest frame.
            hold: the loop is executing a command; keep the current operator.
            pose_wait_s: how long to wait after the hands for this frame's pose (default
                ``perception.pose.max_wait_s``; offline callers pass :data:`WAIT_FOR_OWN_POSE_S`
                so that every frame gets its own pose, as in the sequential path).

        Raises:
            ModelError: MediaPipe, or any later stage, failed on this frame. A failure of a pure
                stage is reported the same way (it becomes ``perception_error``, a stop) and
                logged with its traceback.
        """
        wait = self._cfg.pose.max_wait_s if pose_wait_s is None else pose_wait_s
        with _failures_as_model_error(frame):
            return self._process(frame, hold, wait)

    def _process(self, frame: Frame, hold: bool, pose_wait_s: float) -> PerceptionResult:
        timings: dict[str, float] = {}
        t = frame.t_capture
        ticket = self._start_pose(frame)  # the pose thread works on it while the hands run here
        with _timed(timings, "hand"):
            hands = self._hands.detect(frame)
        pose = self._finish_pose(frame, ticket, pose_wait_s, timings)
        # The second look needs this frame's wrists: a pose from an earlier frame (a lagging pose
        # thread) is not used for it.
        own = () if pose is None or pose[2] != frame.index else pose[0].persons
        hands, looks = self._look_again(frame, hands, own, timings)

        with _timed(timings, "smoothing"):
            centroids = [_centroid(h) for h in hands]
            ids = self._hand_ids.update(centroids, t)
            for closed in self._hand_ids.closed:
                self._tracks.pop(closed, None)
            smoothed: dict[int, HandLandmarks] = {}
            look_of: dict[int, str] = {}
            for track_id, hand, look in zip(ids, hands, looks, strict=True):
                track = self._tracks.get(track_id) or self._new_track(track_id)
                smoothed[track_id] = track.smoother.update(hand, t)
                look_of[track_id] = look
            if pose is not None:  # a new pose result: track it at its own frame's time
                readout, t_pose, _ = pose
                self._persons, self._persons_t = readout.persons, t_pose
                observed_persons = tuple(p.observation for p in self._persons if p.observation)
                self._tracked = self._people.update(observed_persons, t_pose)
                self._person_evidence = self._evidence_of_persons(self._tracked, self._persons)

        with _timed(timings, "classification"):
            faces = face_zones([p.pose for p in self._persons])
            observations: dict[int, HandObservation] = {}
            for track_id, landmarks in smoothed.items():
                result = classify_hand(landmarks, faces=faces)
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
            # A live track whose hand was missed this frame coasts on its evidence filter, so a
            # single missed detection neither stops nor restarts anything.
            coasting: dict[int, HandObservation] = {}
            for track_id, track in self._tracks.items():
                if track_id not in observations:
                    filtered = track.evidence.update(None, 0.0, t)
                    if track.last is not None:
                        coasting[track_id] = replace(track.last, filtered=filtered)
            areas = {k: o.landmarks.area_px() for k, o in observations.items()}
            operator = self._operator.choose(areas, self._hand_ids.live_ids, hold=hold)
            ordered = tuple(
                _with_operator(observations[k]) if k == operator else observations[k]
                for k in self._operator.order(areas, operator)
            )

        current = operator if operator is not None else self._operator.operator
        reported = None if current is None else observations.get(current) or coasting.get(current)
        bystander_stop = self._bystander_stop([*observations.values(), *coasting.values()], reported)
        sample = EvidenceSample(
            evidence_t=t,
            hand=self._operator_evidence(bystander_stop or reported),
            persons=self._person_evidence,
            persons_t=self._persons_t,
        )
        return PerceptionResult(
            frame.index, t, ordered, self._persons, self._tracked, sample, timings,
            persons_t=t if self._persons_t is None else self._persons_t,
            pose_frame_index=None if pose is None else pose[2],
        )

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

    def _operator_evidence(self, hand: HandObservation | None) -> HandEvidence | None:
        if hand is None or hand.filtered is None or hand.filtered.gesture is None:
            # The operator's hand is not seen this frame (or there is no operator).
            return None
        gesture = hand.filtered.gesture
        pointing = gesture is Gesture.POINTING
        direction = hand.direction_smoothed if pointing else None
        return HandEvidence(
            gesture=gesture,
            confidence=hand.filtered.confidence,
            direction=direction,
            angle_deg=hand.angle_smoothed if pointing else None,
            handedness=hand.landmarks.handedness,
        )

    @staticmethod
    def _evidence_of_persons(
        tracked: tuple[TrackedPerson, ...], persons: tuple[PersonReading, ...]
    ) -> tuple[PersonEvidence, ...]:
        evidence = [p.evidence() for p in tracked]
        # Detected but not ranged: count as inside the protective zone (see module docstring).
        evidence += [PersonEvidence(distance_m=0.0) for p in persons if p.estimate is None]
        return tuple(evidence)


def stop_gestures_of(gestures: GesturesConfig) -> frozenset[Gesture]:
    """The gestures bound to ``estop`` in the gesture map."""
    return frozenset(
        g for g in Gesture if (b := gestures.binding(g)) is not None and b.action is GestureAction.ESTOP
    )


def _with_operator(obs: HandObservation) -> HandObservation:
    return replace(obs, is_operator=True)


def _centroid(hand: HandLandmarks) -> tuple[float, float]:
    # In image widths on both axes, so the match distance is isotropic.
    x = float(hand.image[:, 0].mean())
    y = float(hand.image[:, 1].mean()) * hand.image_height / hand.image_width
    return x, y
