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
    """Independent constant-velocity Kalman filters for ``n`` 3-D points, stepped together.

    Each point's filter is filterpy's ``KalmanFilter`` (``dim_x=6, dim_z=3``: ``predict(F, Q)``,
    then ``update(z)`` with its Joseph-form covariance update), written out once over arrays of
    all ``n`` states: 42 filters per hand looped in Python cost ~2 ms a frame, the arrays ~0.1 ms
    (``tests/perception/test_smoothing.py`` checks them against filterpy itself).
    """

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
        # Position known to the measurement noise; velocity unknown (large).
        self._p0 = np.diag([*np.diag(self._r), *(np.ones(3) * 1.0)])
        self._gate = gate_mahalanobis
        self._max_outliers = max_consecutive_outliers
        self._max_fraction = max_outlier_fraction
        self._dropout = dropout_s
        self._x: FloatArray | None = None  # (n, 6) states; None until the first measurement
        self._p = np.empty((n, 6, 6))  # covariances
        self._outliers = np.zeros(n, dtype=np.int64)
        self._last_t: float | None = None
        self.last_rejected = np.zeros(n, dtype=bool)

    def reset(self) -> None:
        """Forget the state; the next update starts from its measurement."""
        self._x = None
        self._last_t = None
        self._outliers[:] = 0

    def _start(self, points: FloatArray) -> None:
        self._x = np.hstack([points, np.zeros((self._n, 3))])
        self._p = np.broadcast_to(self._p0, (self._n, 6, 6)).copy()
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
        if self._x is None or dt is None or dt <= 0.0 or dt > self._dropout:
            self._start(z)
            self._last_t = t
            return z.copy()
        self._last_t = t
        f, q = _transition(dt), _process_noise(dt, self._accel_std)
        # predict: x = F x, P = F P F' + Q
        x = self._x @ f.T
        p = f @ self._p @ f.T + q
        innovation = z - x[:, :3]  # H picks the position
        s = p[:, :3, :3] + self._r
        s_inv_y = np.linalg.solve(s, innovation[:, :, None])[:, :, 0]
        distances = np.sqrt(np.einsum("ij,ij->i", innovation, s_inv_y))
        if np.mean(distances > self._gate) > self._max_fraction:
            self._start(z)  # the whole hand moved or changed shape: follow it at once
            return z.copy()
        outlier = distances > self._gate
        accept = ~outlier
        # update the accepted points: K = P H' S^-1, x += K y, P = (I-KH) P (I-KH)' + K R K'
        gain = np.linalg.solve(s[accept], p[accept][:, :, :3].transpose(0, 2, 1)).transpose(0, 2, 1)
        x[accept] += np.einsum("nij,nj->ni", gain, innovation[accept])
        i_kh = np.broadcast_to(np.eye(6), (len(gain), 6, 6)).copy()
        i_kh[:, :, :3] -= gain
        p[accept] = i_kh @ p[accept] @ i_kh.transpose(0, 2, 1) + gain @ self._r @ gain.transpose(0, 2, 1)
        self._outliers[accept] = 0
        self._outliers[outlier] += 1
        restart = outlier & (self._outliers > self._max_outliers)
        x[restart] = np.hstack([z[restart], np.zeros((int(restart.sum()), 3))])
        p[restart] = self._p0
        self._outliers[restart] = 0
        self._x, self._p = x, p
        self.last_rejected = outlier & ~restart
        return x[:, :3].copy()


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
