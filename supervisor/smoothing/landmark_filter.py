"""Constant-velocity Kalman filters (filterpy) over hand landmarks (pure).

Each of the 21 landmarks has its own filter per coordinate set (image and world), state
``[x, y, z, vx, vy, vz]``. ``dt`` comes from the capture times passed in, never from a clock.

* **Outlier gating:** before an update, the measurement's Mahalanobis distance from the
  prediction is computed; beyond ``gate_mahalanobis`` standard deviations the measurement is
  skipped (the prediction stands). After ``max_consecutive_outliers`` skips in a row the filter
  restarts from the measurement: the hand really moved, the filter was wrong.
* **Whole-hand changes pass at once:** when more than ``max_outlier_fraction`` of the points are
  outliers in the same frame, the hand moved fast or changed shape (fist → open palm): every
  filter restarts from the measurement, so smoothing never delays an e-stop gesture. Only
  isolated jumps of a few landmarks (MediaPipe glitches) are gated.
* **Dropout reset:** a gap longer than ``dropout_s`` (or time going backwards) restarts every
  filter from the next measurement, so a hand that reappears elsewhere is not dragged.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from supervisor.config.perception import LandmarkFilterConfig
from supervisor.gestures.landmarks import NUM_LANDMARKS, HandLandmarks

FloatArray = npt.NDArray[np.float64]

_H = np.hstack([np.eye(3), np.zeros((3, 3))])


def _transition(dt: float) -> FloatArray:
    f = np.eye(6)
    f[0:3, 3:6] = np.eye(3) * dt
    return f


def _process_noise(dt: float, accel_std: float) -> FloatArray:
    # filterpy builds the per-axis [pos, vel] block; order_by_dim=False lays it out as x,y,z,vx,vy,vz.
    q: FloatArray = Q_discrete_white_noise(
        dim=2, dt=dt, var=accel_std**2, block_size=3, order_by_dim=False
    )
    return q


class PointFilterBank:
    """Independent constant-velocity Kalman filters for ``n`` 3-D points."""

    def __init__(
        self,
        n: int,
        *,
        accel_std: float,
        measurement_std: float,
        gate_mahalanobis: float,
        max_consecutive_outliers: int,
        dropout_s: float,
        max_outlier_fraction: float = 0.25,
    ) -> None:
        self._n = n
        self._accel_std = accel_std
        self._r = np.eye(3) * measurement_std**2
        self._gate = gate_mahalanobis
        self._max_outliers = max_consecutive_outliers
        self._max_fraction = max_outlier_fraction
        self._dropout = dropout_s
        self._filters: list[KalmanFilter] = []
        self._outliers = np.zeros(n, dtype=np.int64)
        self._last_t: float | None = None
        self.last_rejected = np.zeros(n, dtype=bool)

    @property
    def initialised(self) -> bool:
        return bool(self._filters)

    def reset(self) -> None:
        """Forget the state; the next update starts from its measurement."""
        self._filters = []
        self._last_t = None
        self._outliers[:] = 0

    def _start(self, points: FloatArray) -> None:
        self._filters = []
        for p in points:
            kf = KalmanFilter(dim_x=6, dim_z=3)
            kf.x = np.concatenate([p, np.zeros(3)])
            # Position known to the measurement noise; velocity unknown (large).
            kf.P = np.diag([*np.diag(self._r), *(np.ones(3) * 1.0)])
            kf.H = _H
            kf.R = self._r
            self._filters.append(kf)
        self._outliers[:] = 0
        self.last_rejected = np.zeros(self._n, dtype=bool)

    def update(self, points: npt.ArrayLike, t: float) -> FloatArray:
        """Filter one measurement of all points taken at capture time ``t``.

        Returns:
            (n, 3) filtered positions. ``last_rejected`` marks the points gated as outliers.

        Raises:
            ValueError: ``points`` is not (n, 3).
        """
        z = np.asarray(points, dtype=np.float64)
        if z.shape != (self._n, 3):
            raise ValueError(f"expected ({self._n}, 3) points, got {z.shape}")
        dt = None if self._last_t is None else t - self._last_t
        if not self._filters or dt is None or dt <= 0.0 or dt > self._dropout:
            self._start(z)
            self._last_t = t
            return z.copy()
        self._last_t = t
        f, q = _transition(dt), _process_noise(dt, self._accel_std)
        distances = np.empty(self._n)
        for i, kf in enumerate(self._filters):
            kf.predict(F=f, Q=q)
            innovation = z[i] - _H @ kf.x
            s = _H @ kf.P @ _H.T + self._r
            distances[i] = float(np.sqrt(innovation @ np.linalg.solve(s, innovation)))
        if np.mean(distances > self._gate) > self._max_fraction:
            self._start(z)  # the whole hand moved or changed shape: follow it at once
            return z.copy()
        out = np.empty_like(z)
        rejected = np.zeros(self._n, dtype=bool)
        for i, kf in enumerate(self._filters):
            if distances[i] > self._gate:
                self._outliers[i] += 1
                if self._outliers[i] > self._max_outliers:
                    kf.x = np.concatenate([z[i], np.zeros(3)])
                    kf.P = np.diag([*np.diag(self._r), *(np.ones(3) * 1.0)])
                    self._outliers[i] = 0
                else:
                    rejected[i] = True
            else:
                kf.update(z[i])
                self._outliers[i] = 0
            out[i] = kf.x[:3]
        self.last_rejected = rejected
        return out


class LandmarkSmoother:
    """Smooths one tracked hand's image and world landmarks over time (pure)."""

    def __init__(self, cfg: LandmarkFilterConfig, dropout_s: float) -> None:
        def bank(accel_std: float, measurement_std: float) -> PointFilterBank:
            return PointFilterBank(
                NUM_LANDMARKS,
                accel_std=accel_std,
                measurement_std=measurement_std,
                gate_mahalanobis=cfg.gate_mahalanobis,
                max_consecutive_outliers=cfg.max_consecutive_outliers,
                dropout_s=dropout_s,
                max_outlier_fraction=cfg.max_outlier_fraction,
            )

        self._image = bank(cfg.image_accel_std, cfg.image_measurement_std)
        self._world = bank(cfg.world_accel_std, cfg.world_measurement_std)

    def reset(self) -> None:
        self._image.reset()
        self._world.reset()

    @property
    def rejected_fraction(self) -> float:
        """Share of image landmarks gated as outliers in the last update."""
        return float(np.mean(self._image.last_rejected))

    def update(self, hand: HandLandmarks, t: float) -> HandLandmarks:
        """The smoothed hand at capture time ``t``.

        Image coordinates are filtered in pixel-proportional units (x and y scaled by the image
        width) so that the noise model is isotropic on non-square images.
        """
        aspect = np.array([1.0, hand.image_height / hand.image_width, 1.0])
        image = self._image.update(hand.image * aspect, t) / aspect
        world = self._world.update(hand.world, t)
        return HandLandmarks(
            image=image,
            world=world,
            handedness=hand.handedness,
            handedness_score=hand.handedness_score,
            image_width=hand.image_width,
            image_height=hand.image_height,
        )
