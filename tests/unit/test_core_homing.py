"""The return-to-start controller, closed-loop with the ideal base model of ``simulate``."""

from __future__ import annotations

import math

import pytest

from supervisor.config.control import HomeConfig
from supervisor.core.homing import home_step
from supervisor.vocabulary import Pose2D, wrap_angle

CFG = HomeConfig()


@pytest.mark.parametrize(("angle", "wrapped"), [(0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi),
                                                (3 * math.pi / 2, -math.pi / 2), (-7.0, -7.0 + 2 * math.pi)])
def test_wrap_angle(angle: float, wrapped: float) -> None:
    assert wrap_angle(angle) == pytest.approx(wrapped)


def test_turns_on_the_spot_when_the_start_is_behind() -> None:
    step = home_step(Pose2D(1.0, 0.0, 0.0), Pose2D(), CFG)  # facing away from the start
    assert (step.linear, abs(step.angular), step.reached) == (0.0, CFG.max_angular_radps, False)


def test_drives_when_facing_the_start() -> None:
    step = home_step(Pose2D(2.0, 0.0, math.pi), Pose2D(), CFG)
    assert (step.linear, step.angular) == pytest.approx((CFG.max_linear_mps, 0.0))


def test_aligns_the_heading_at_the_start_position() -> None:
    step = home_step(Pose2D(0.01, 0.0, 1.0), Pose2D(), CFG)
    assert (step.linear, step.angular < 0, step.reached) == (0.0, True, False)


def test_reached_within_both_tolerances() -> None:
    assert home_step(Pose2D(0.03, 0.02, 0.05), Pose2D(), CFG).reached


@pytest.mark.parametrize("pose", [Pose2D(1.5, -0.7, 2.0), Pose2D(-2.0, 1.0, -3.0), Pose2D(0.3, 0.3, 0.0),
                                  Pose2D(0.0, -3.0, math.pi / 2)])
def test_converges_from_anywhere(pose: Pose2D) -> None:
    start = Pose2D(0.2, -0.1, 0.5)
    dt = 0.02
    for _ in range(int(CFG.timeout_s / dt)):
        step = home_step(pose, start, CFG)
        if step.reached:
            break
        assert abs(step.linear) <= CFG.max_linear_mps and abs(step.angular) <= CFG.max_angular_radps
        pose = pose.moved(step.linear * dt, step.angular * dt)
    assert step.reached and pose.distance_to(start) <= CFG.position_tolerance_m
