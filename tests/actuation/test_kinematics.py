"""Differential-drive kinematics: twist -> wheel counts/s, wheel positions -> odometry."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from supervisor.actuation.kinematics import BaseGeometry, Odometry
from supervisor.config.can import CanConfig
from supervisor.vocabulary import Pose2D

GEOMETRY = BaseGeometry.from_config(CanConfig())


def test_counts_per_metre_from_the_config() -> None:
    g = GEOMETRY
    assert g.counts_per_metre == pytest.approx(10.0 * 4096 / (2 * math.pi * 0.08))


def test_straight_and_spin() -> None:
    left, right = GEOMETRY.wheel_velocities(0.5, 0.0)
    assert left == right == round(0.5 * GEOMETRY.counts_per_metre)
    left, right = GEOMETRY.wheel_velocities(0.0, 1.0)
    assert left == -right == -round(0.2 * GEOMETRY.counts_per_metre)  # track 0.4 m: +-0.2 m/s


@pytest.mark.parametrize("inverted", [False, True])
@pytest.mark.parametrize(("linear", "angular"), [(0.3, 0.0), (0.2, 0.4), (0.0, -0.8), (-0.1, 0.25)])
def test_body_twist_inverts_wheel_velocities(inverted: bool, linear: float, angular: float) -> None:
    g = BaseGeometry.from_config(CanConfig(right_inverted=inverted))
    back = g.body_twist(*g.wheel_velocities(linear, angular))
    assert back == pytest.approx((linear, angular), abs=1e-4)  # counts are rounded to integers


def test_inverted_right_motor() -> None:
    g = BaseGeometry.from_config(CanConfig(right_inverted=True))
    left, right = g.wheel_velocities(0.5, 0.0)
    assert right == -left
    odo = Odometry(g)
    odo.update(0, 0)
    pose = odo.update(round(g.counts_per_metre), -round(g.counts_per_metre))
    assert pose.x == pytest.approx(1.0, abs=1e-4) and pose.theta == pytest.approx(0.0, abs=1e-6)


def test_odometry_starts_unknown_and_survives_int32_wrap() -> None:
    odo = Odometry(GEOMETRY)
    assert odo.pose is None
    start = (1 << 31) - 100
    odo.update(start, start)
    wrapped = -(1 << 31) + 900  # +1000 counts across the int32 limit
    pose = odo.update(wrapped, wrapped)
    assert pose.x == pytest.approx(1000 / GEOMETRY.counts_per_metre)


@given(st.floats(-0.5, 0.5), st.floats(-1.5, 1.5), st.floats(0.2, 3.0))
def test_wheel_counts_integrated_give_the_ideal_base_motion(
    linear: float, angular: float, duration: float
) -> None:
    left_v, right_v = GEOMETRY.wheel_velocities(linear, angular)
    odo = Odometry(GEOMETRY)
    odo.update(0, 0)
    dt, pos_l, pos_r = 0.01, 0.0, 0.0
    ideal = Pose2D()
    for _ in range(round(duration / dt)):
        pos_l += left_v * dt
        pos_r += right_v * dt
        pose = odo.update(round(pos_l), round(pos_r))
        ideal = ideal.moved(linear * dt, angular * dt)
    assert pose.distance_to(ideal) < 0.01
    assert math.remainder(pose.theta - ideal.theta, 2 * math.pi) == pytest.approx(0.0, abs=0.01)
