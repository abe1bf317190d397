"""The acceleration limiter between the core and the drives (pure), and its ISO/TS 15066 check."""

from __future__ import annotations

from itertools import pairwise

import pytest
from hypothesis import given
from hypothesis import strategies as st

from supervisor.actuation.accel_limit import AccelerationLimiter, max_wheel_step
from supervisor.actuation.kinematics import BaseGeometry
from supervisor.config.can import CanConfig
from supervisor.config.drives import MotionLimits
from supervisor.errors import ConfigError
from supervisor.files.config_file import load_config

LIMITS = MotionLimits()
PERIOD = 0.02
TWISTS = st.tuples(st.floats(-0.5, 0.5), st.floats(-1.5, 1.5))


@given(st.lists(st.tuples(TWISTS, st.floats(0.0, 0.2)), min_size=1, max_size=60))
def test_no_wheel_demand_changes_faster_than_the_limit_whatever_the_commands_and_tick_gaps(
    steps: list[tuple[tuple[float, float], float]],
) -> None:
    cfg = CanConfig()
    geometry = BaseGeometry.from_config(cfg)
    limiter = AccelerationLimiter(LIMITS, PERIOD)
    bound = max_wheel_step(LIMITS, cfg.track_width_m, geometry.counts_per_metre, PERIOD)
    now, wheels = 0.0, [(0, 0)]
    for (linear, angular), gap in steps:
        now += gap  # a stalled loop (gap > period) must not turn into a jump
        wheels.append(geometry.wheel_velocities(*limiter.step(linear, angular, now)))
    for (l0, r0), (l1, r1) in pairwise(wheels):
        assert abs(l1 - l0) <= bound + 1 and abs(r1 - r0) <= bound + 1


def test_ramps_up_and_down_at_their_own_rates_and_reaches_the_command() -> None:
    limits = MotionLimits(max_linear_acceleration_mps2=1.0, stop_deceleration_mps2=0.5)
    limiter = AccelerationLimiter(limits, 0.1)
    ups = [limiter.step(0.3, 0.0, 0.1 * k)[0] for k in range(1, 6)]
    assert ups == pytest.approx([0.1, 0.2, 0.3, 0.3, 0.3])
    downs = [limiter.step(0.0, 0.0, 0.5 + 0.1 * k)[0] for k in range(1, 8)]
    assert downs == pytest.approx([0.25, 0.2, 0.15, 0.1, 0.05, 0.0, 0.0])
    assert not limiter.moving


def test_reversing_slows_through_zero_first() -> None:
    limits = MotionLimits(max_linear_acceleration_mps2=1.0, stop_deceleration_mps2=1.0)
    limiter = AccelerationLimiter(limits, 0.1)
    limiter.linear = 0.15
    steps = [limiter.step(-0.3, 0.0, 0.1 * k)[0] for k in range(1, 5)]
    assert steps == pytest.approx([0.05, 0.0, -0.1, -0.2])


def test_a_quick_stop_is_zero_at_once() -> None:
    limiter = AccelerationLimiter(LIMITS, PERIOD)
    for k in range(100):
        limiter.step(0.5, 1.0, k * PERIOD)
    limiter.reset(2.0)
    assert (limiter.linear, limiter.angular, limiter.moving) == (0.0, 0.0, False)


def test_stopping_distance_may_not_assume_more_braking_than_the_quick_stop_gives() -> None:
    with pytest.raises(ConfigError) as err:
        load_config(None, overrides={"proximity": {"separation": {"robot_deceleration_mps2": 2.0}}})
    assert any(
        "proximity.separation.robot_deceleration_mps2: 2 m/s² is more than the drives brake in a quick stop"
        in e for e in err.value.errors
    ), err.value.errors
