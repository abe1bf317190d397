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

A :class:`~supervisor.perception.degrade.DegradePlan` (:meth:`PerceptionPipeline.set_plan`, set by
the camera source when perception falls behind the camera) sheds optional looks and gives the
pose model only every k-th frame; the frames in between collect a pose result that finished
meanwhile without waiting for one.

The two hand stages are modules of their own: the look cascade
(:mod:`~supervisor.perception.hand_looks`: the first look, then the second look around pose wrists
without a hand, the zoomed-out frame, the close-up) and the per-track stage
(:mod:`~supervisor.perception.hand_tracks`: tracking, smoothing, classification, the operator and
the bystander's stop). In a still (:meth:`PerceptionPipeline.observe`) a hand read as no gesture
is read again (:mod:`~supervisor.perception.reread`); a stream reads it on its tracking crop in
the next frame anyway. The faces of the newest pose go to the classifier, so a hand on a face is
never a motion gesture (:mod:`supervisor.gestures.face`). Every person in view goes into the
sample, not only the operator. A person the pose model found but whose distance could not be
measured at all is reported at distance 0 (inside the protective zone): an unranged person must
not count as nobody.

:meth:`PerceptionPipeline.observe` is the unsmoothed per-frame view (``detect`` uses it);
:meth:`PerceptionPipeline.process` adds tracking and smoothing (``replay``, the daemon).
Both raise :class:`~supervisor.errors.ModelError` when MediaPipe fails; the camera
evidence source turns that into the ``perception_error`` fault.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from supervisor.config.gestures import GesturesConfig
from supervisor.config.perception import PerceptionConfig
from supervisor.config.proximity import ProximityConfig
from supervisor.core.zones import Zone, ZoneDistances, separation_distances, zone_of
from supervisor.errors import ModelError
from supervisor.gestures.reread import classify_with_rereads
from supervisor.perception.degrade import DegradePlan
from supervisor.perception.faces import face_zones
from supervisor.perception.frames import Frame
from supervisor.perception.hand_looks import HandLooks
from supervisor.perception.hand_tracks import HandObservation, HandTracks, stop_gestures_of, with_operator
from supervisor.perception.landmarkers import PoseLandmarkerEdge, RunMode
from supervisor.perception.models import ModelKind, resolve_model
from supervisor.perception.newest_frame_worker import NewestFrameWorker, WorkerStats
from supervisor.perception.stage_timing import failures_as_model_error, timed
from supervisor.proximity.camera import CameraGeometry
from supervisor.proximity.distance import DistanceEstimate
from supervisor.proximity.landmarks import PoseLandmarks
from supervisor.proximity.people import observe_person
from supervisor.proximity.tracker import DistanceTracker, PersonObservation, TrackedPerson
from supervisor.vocabulary import EvidenceSample, Gesture, PersonEvidence

Box = tuple[float, float, float, float]
# Offline callers (observe, replay, bench) wait for each frame's own pose; this only ends a hang.
WAIT_FOR_OWN_POSE_S = 30.0
#: The second look takes the wrists of a pose at most this many camera frames older than the frame
#: (67 ms at 30 frames/s: a wrist moves a few pixels; the crop is 1.6 forearms wide).
SECOND_LOOK_MAX_POSE_AGE_FRAMES = 2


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
        self._pose: PoseLandmarkerEdge | None = None
        if pose_model is not None and perception.pose.enabled:
            self._pose = PoseLandmarkerEdge(pose_model, perception.pose, mode)
        try:
            self._looks = HandLooks(hand_model, perception.hands, mode, with_pose=self._pose is not None)
        except BaseException:
            if self._pose is not None:
                self._pose.close()
            raise
        self._camera = CameraGeometry.from_config(proximity.camera)
        self._pose_worker: NewestFrameWorker[_PoseReadout] | None = None
        if self._pose is not None and perception.pose.concurrent:
            self._pose_worker = NewestFrameWorker("pose", self._read_pose)
        # persons of the newest pose result, reused until the next one arrives
        self._persons: tuple[PersonReading, ...] = ()
        self._persons_index: int | None = None  # the frame they come from
        self._plan = DegradePlan()
        self._pose_submitted: int | None = None  # index of the last frame given to the pose model
        self._pose_ticket: int | None = None
        self._tracked: tuple[TrackedPerson, ...] = ()
        self._person_evidence: tuple[PersonEvidence, ...] = ()
        # None: no pose model, the persons (none) are as new as the hands
        self._persons_t: float | None = -math.inf if self._pose is not None else None
        self.zones: ZoneDistances = separation_distances(proximity)
        self._hands = HandTracks(perception, stop_gestures)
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
        return self._looks.has_second_look

    @property
    def has_zoom_out(self) -> bool:
        return self._looks.has_zoom_out

    @property
    def has_close_up(self) -> bool:
        return self._looks.has_close_up

    @property
    def optional_looks(self) -> tuple[str, ...]:
        """The optional looks loaded, which a :class:`DegradePlan` may shed."""
        return self._looks.optional

    def set_plan(self, plan: DegradePlan) -> None:
        """Shed (or restore) optional work from the next frame on (the caller's thread)."""
        self._plan = plan

    def pose_worker_stats(self) -> WorkerStats | None:
        """Counters of the pose thread (``None`` when pose runs inline or is disabled)."""
        return None if self._pose_worker is None else self._pose_worker.stats()

    def close(self) -> None:
        """Stop the pose thread, release the landmarkers. Safe to call twice."""
        stopped = self._pose_worker is None or self._pose_worker.close()
        self._looks.close()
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

    def _pose_due(self, frame: Frame) -> bool:
        """Whether this frame goes to the pose model (every ``plan.pose_every``-th camera frame)."""
        last = self._pose_submitted
        every = self._plan.pose_every
        if every <= 1 or last is None or frame.index < last or frame.index - last >= every:
            self._pose_submitted = frame.index
            return True
        return False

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
            with timed(timings, "pose_wait"):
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

    def observe(self, frame: Frame) -> PerceptionResult:
        """Raw per-frame view: every hand classified on its own, every person ranged on their own.

        Raises:
            ModelError: MediaPipe or a later stage failed on this frame (see :meth:`process`).
        """
        with failures_as_model_error(frame):
            return self._observe(frame)

    def _observe(self, frame: Frame) -> PerceptionResult:
        timings: dict[str, float] = {}
        ticket = self._start_pose(frame)
        with timed(timings, "hand"):
            hands = self._looks.first(frame)
        pose = self._finish_pose(frame, ticket, WAIT_FOR_OWN_POSE_S, timings)
        if self._pose is not None and pose is None:
            raise ModelError(f"pose gave no result for frame {frame.index} within {WAIT_FOR_OWN_POSE_S} s")
        persons = () if pose is None else pose[0].persons
        hands, looks = self._looks.again(frame, hands, [p.pose for p in persons], timings)
        faces = face_zones([p.pose for p in persons])
        with timed(timings, "reread"):
            rereads = self._looks.rereads(frame, hands)
        with timed(timings, "classification"):
            observed = [
                HandObservation(h, classify_with_rereads(h, again, faces=faces, other_hands=hands),
                                look=look, rereads=again)
                for h, look, again in zip(hands, looks, rereads, strict=True)
            ]
        # Operator rule without history: the largest hand first.
        observed.sort(key=lambda o: -o.landmarks.area_px())
        if observed:
            observed[0] = with_operator(observed[0])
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
        with failures_as_model_error(frame):
            return self._process(frame, hold, wait)

    def _process(self, frame: Frame, hold: bool, pose_wait_s: float) -> PerceptionResult:
        timings: dict[str, float] = {}
        t = frame.t_capture
        due = self._pose_due(frame)
        ticket = self._start_pose(frame) if due else None  # the pose thread works while the hands run
        self._pose_ticket = self._pose_ticket if ticket is None else ticket
        with timed(timings, "hand"):
            hands = self._looks.first(frame)
        pose = None
        if due:
            pose = self._finish_pose(frame, ticket, pose_wait_s, timings)
        elif self._pose_worker is not None and self._pose_ticket is not None:  # a result may be new
            pose = self._finish_pose(frame, self._pose_ticket, 0.0, timings)
        if pose is not None:  # a new pose result: track it at its own frame's time
            with timed(timings, "smoothing"):
                readout, t_pose, self._persons_index = pose
                self._persons, self._persons_t = readout.persons, t_pose
                observed_persons = tuple(p.observation for p in self._persons if p.observation)
                self._tracked = self._people.update(observed_persons, t_pose)
                self._person_evidence = self._evidence_of_persons(self._tracked, self._persons)
        # The second look needs the wrists where they are now: a pose at most two frames old
        recent = self._persons_index is not None and (
            0 <= frame.index - self._persons_index <= SECOND_LOOK_MAX_POSE_AGE_FRAMES
        )
        wrists = [p.pose for p in self._persons] if recent else []
        hands, looks = self._looks.again(frame, hands, wrists, timings, self._plan.looks_off)

        with timed(timings, "classification"):
            faces = face_zones([p.pose for p in self._persons])
        seen = self._hands.update(hands, looks, faces, t, hold=hold, timings=timings)
        sample = EvidenceSample(
            evidence_t=t, hand=seen.operator, persons=self._person_evidence, persons_t=self._persons_t
        )
        return PerceptionResult(
            frame.index, t, seen.hands, self._persons, sample=sample, timings_s=timings,
            persons_t=t if self._persons_t is None else self._persons_t,
            pose_frame_index=None if pose is None else pose[2],
        )

    @staticmethod
    def _evidence_of_persons(
        tracked: tuple[TrackedPerson, ...], persons: tuple[PersonReading, ...]
    ) -> tuple[PersonEvidence, ...]:
        evidence = [p.evidence() for p in tracked]
        # Detected but not ranged: count as inside the protective zone (see module docstring).
        evidence += [PersonEvidence(distance_m=0.0) for p in persons if p.estimate is None]
        return tuple(evidence)


__all__ = ["WAIT_FOR_OWN_POSE_S", "PerceptionPipeline", "PerceptionResult", "PersonReading"]
