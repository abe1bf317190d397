"""Per-person distance tracking over time: one constant-velocity Kalman filter per person (pure).

Every person in view is tracked, not only the operator: the nearest one decides the zone.
Detections are matched to tracks by image position (greedy, nearest bounding-box centre first,
in units of the box height; :func:`~supervisor.smoothing.tracking.greedy_match`). A missed
detection lets the track coast on its prediction with growing uncertainty until
``tracking.max_coast_s``; a coasting track never drifts farther away than where it was last seen.

Gating is deliberately asymmetric, because the two errors are not equally bad: a measurement
much *nearer* than the track re-starts the filter at once (someone really may have stepped in,
or a second person took the place of the first), while one much *farther* is skipped, as an
outlier, unless it repeats on the next frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from supervisor.config.proximity import TrackingConfig
from supervisor.proximity.distance import DistanceEstimate
from supervisor.smoothing.tracking import greedy_match
from supervisor.vocabulary import PersonEvidence

_INITIAL_SPEED_SIGMA = 1.0  # m/s: a new person may be walking
_FAR_OUTLIERS_TO_ACCEPT = 2


@dataclass(frozen=True, slots=True)
class PersonObservation:
    """One person measured in one frame.

    Attributes:
        estimate: the distance estimate of this frame.
        bbox: ``(x, y, w, h)`` in pixels of the person's landmarks.
        score: detection confidence (e.g. mean landmark visibility), for reports only.
    """

    estimate: DistanceEstimate
    bbox: tuple[float, float, float, float]
    score: float = 1.0


@dataclass(frozen=True, slots=True)
class TrackedPerson:
    """A tracked person after an update.

    Attributes:
        track_id: stable id while the person stays tracked.
        distance_m: filtered horizontal distance.
        sigma_m: its one-sigma uncertainty.
        velocity_mps: rate of change of the distance (negative: approaching).
        bbox: last measured bounding box in pixels.
        last_seen: time of the last measurement.
        coasting: not measured in this update (prediction only).
    """

    track_id: int
    distance_m: float
    sigma_m: float
    velocity_mps: float
    bbox: tuple[float, float, float, float]
    last_seen: float
    coasting: bool

    def evidence(self) -> PersonEvidence:
        """The value the core consumes."""
        return PersonEvidence(self.distance_m, self.sigma_m, self.track_id)


class _Track:
    def __init__(self, track_id: int, obs: PersonObservation, now: float, cfg: TrackingConfig) -> None:
        self.track_id = track_id
        self.cfg = cfg
        self.kf = KalmanFilter(dim_x=2, dim_z=1)
        self.kf.H = np.array([[1.0, 0.0]])
        self._restart(obs, now)

    def _restart(self, obs: PersonObservation, now: float) -> None:
        est = obs.estimate
        self.kf.x = np.array([[est.distance_m], [0.0]])
        self.kf.P = np.diag([est.sigma_m**2, _INITIAL_SPEED_SIGMA**2])
        self.t = now
        self.last_seen = now
        self.last_distance = est.distance_m
        self.bbox = obs.bbox
        self.far_outliers = 0

    def predict(self, now: float) -> None:
        dt = now - self.t
        if dt <= 0.0:
            return
        self.kf.F = np.array([[1.0, dt], [0.0, 1.0]])
        self.kf.Q = Q_discrete_white_noise(dim=2, dt=dt, var=self.cfg.process_accel_mps2**2)
        self.kf.predict()
        self.t = now

    def update(self, obs: PersonObservation, now: float) -> None:
        est = obs.estimate
        self.bbox = obs.bbox
        r = max(est.sigma_m, 1e-3) ** 2
        innovation = est.distance_m - float(self.kf.x[0, 0])
        spread = math.sqrt(float(self.kf.P[0, 0]) + r)
        if innovation < -self.cfg.gate_sigma * spread:
            self._restart(obs, now)  # much nearer: believe it now
            return
        if innovation > self.cfg.gate_sigma * spread:
            self.far_outliers += 1
            if self.far_outliers < _FAR_OUTLIERS_TO_ACCEPT:
                self.last_seen = now  # seen, but the reading is not trusted
                return
            self._restart(obs, now)
            return
        self.far_outliers = 0
        self.kf.update(np.array([[est.distance_m]]), R=np.array([[r]]))
        self.last_seen = now
        self.last_distance = float(self.kf.x[0, 0])

    def snapshot(self, now: float) -> TrackedPerson:
        distance = float(self.kf.x[0, 0])
        coasting = self.last_seen < now
        if coasting:
            distance = min(distance, self.last_distance)  # never coast away
        return TrackedPerson(
            track_id=self.track_id,
            distance_m=max(distance, 0.0),
            sigma_m=math.sqrt(max(float(self.kf.P[0, 0]), 0.0)),
            velocity_mps=float(self.kf.x[1, 0]),
            bbox=self.bbox,
            last_seen=self.last_seen,
            coasting=coasting,
        )


def _image_jump(a: tuple[float, float, float, float], b: tuple[float, float, float, float]) -> float:
    """Distance between box centres in units of the larger box height."""
    dx = (a[0] + a[2] / 2.0) - (b[0] + b[2] / 2.0)
    dy = (a[1] + a[3] / 2.0) - (b[1] + b[3] / 2.0)
    return math.hypot(dx, dy) / max(a[3], b[3], 1.0)


class DistanceTracker:
    """Tracks every person's distance across frames. Pure: time comes in as ``now``."""

    def __init__(self, cfg: TrackingConfig | None = None) -> None:
        self.cfg = cfg or TrackingConfig()
        self._tracks: list[_Track] = []
        self._next_id = 1

    def update(self, observations: tuple[PersonObservation, ...], now: float) -> tuple[TrackedPerson, ...]:
        """Fold in the people measured in the frame captured at ``now``.

        Args:
            observations: everyone measured in this frame (may be empty: nobody seen).
            now: the frame's capture time in seconds; must not go backwards.

        Returns:
            Every live track, nearest first (coasting ones included).

        Raises:
            ValueError: ``now`` is earlier than a previous update.
        """
        if any(now < t.t for t in self._tracks):
            raise ValueError(f"tracker time went backwards to {now}")
        for track in self._tracks:
            track.predict(now)
        candidates = sorted(
            (_image_jump(track.bbox, obs.bbox), ti, oi)
            for ti, track in enumerate(self._tracks)
            for oi, obs in enumerate(observations)
        )
        used_obs: set[int] = set()
        for ti, oi in greedy_match(candidates, self.cfg.max_image_jump):
            self._tracks[ti].update(observations[oi], now)
            used_obs.add(oi)
        for oi, obs in enumerate(observations):
            if oi not in used_obs:
                self._tracks.append(_Track(self._next_id, obs, now, self.cfg))
                self._next_id += 1
        self._tracks = [t for t in self._tracks if now - t.last_seen <= self.cfg.max_coast_s]
        people = [t.snapshot(now) for t in self._tracks]
        return tuple(sorted(people, key=lambda p: p.distance_m))

    def reset(self) -> None:
        """Forget every track (after a camera dropout longer than any coast)."""
        self._tracks.clear()
