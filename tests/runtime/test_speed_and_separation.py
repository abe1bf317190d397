"""Speed and separation monitoring with the whole loop and the simulated drives (issue 21).

The person is a standard adult projected through the configured camera model and ranged by the
real estimator (:func:`supervisor.proximity.distance.estimate_person_distance`), as the pipeline
ranges a pose: the distance and its sigma reach the core as the pipeline would hand them over.
The operator points N (0.3 m/s) throughout; what the base does is read from the simulated
drives' own velocity.
"""

from __future__ import annotations

import itertools

import pytest

from supervisor.actuation.kinematics import BaseGeometry
from supervisor.config.schema import SupervisorConfig
from supervisor.core.zones import separation_distances
from supervisor.proximity.camera import CameraGeometry
from supervisor.proximity.distance import estimate_person_distance
from supervisor.safety.person_check import STANDARD_ADULT
from supervisor.safety.standard_adult import project_person
from supervisor.vocabulary import Direction, EvidenceSample, Gesture, HandEvidence, PersonEvidence, State

from .harness import Harness, build_harness

POINT_N = HandEvidence(Gesture.POINTING, 0.95, Direction.N)


def ranged(cfg: SupervisorConfig, true_m: float) -> PersonEvidence:
    """A standard adult at ``true_m`` as the real estimator ranges them."""
    camera = CameraGeometry.from_config(cfg.proximity.camera)
    est = estimate_person_distance(project_person(camera, STANDARD_ADULT, true_m), camera,
                                   cfg.proximity.body, cfg.proximity.estimator)  # fmt: skip
    assert est is not None
    return PersonEvidence(est.distance_m, est.sigma_m, track_id=1)


class PersonSource:
    """The operator's hand and one person at ``distance_m`` (set by the test), fresh every poll."""

    def __init__(self, cfg: SupervisorConfig) -> None:
        self.cfg = cfg
        self.hand: HandEvidence | None = None
        self.distance_m: float | None = None
        self.reset_next = False

    def poll(self, now: float) -> EvidenceSample:
        reset, self.reset_next = self.reset_next, False
        persons = () if self.distance_m is None else (ranged(self.cfg, self.distance_m),)
        return EvidenceSample(evidence_t=now, hand=self.hand, persons=persons, reset_requested=reset)

    def close(self) -> None:
        pass


def _start(distance_m: float) -> tuple[Harness, PersonSource]:
    cfg = SupervisorConfig()
    source = PersonSource(cfg)
    h = build_harness(source, boot=True)
    source.cfg = h.cfg
    source.distance_m = distance_m
    h.run_ticks(20)
    source.reset_next = True
    h.run_ticks(2)
    return h, source


def _wheel_mps(h: Harness) -> float:
    per_m = BaseGeometry.from_config(h.cfg.can).counts_per_metre
    return max(abs(s.velocity) for s in h.sims) / per_m


def test_an_operator_at_2_m_drives_the_base_slowly_and_at_0_8_m_it_does_not_move() -> None:
    speeds: dict[float, float] = {}
    states: dict[float, State] = {}
    for distance in (3.0, 2.0, 0.8):
        h, source = _start(distance)
        try:
            source.hand = POINT_N
            h.run_ticks(250)  # 1 s hold to confirm, then 4 s of pointing
            speeds[distance] = _wheel_mps(h)
            states[distance] = h.records[-1].result.state
        finally:
            h.close()
    zones = separation_distances(SupervisorConfig().proximity, SupervisorConfig().can.limits)
    print(f"operator pointing N (0.3 m/s): wheel speed at 3 m {speeds[3.0]:.3f} m/s, at 2 m "
          f"{speeds[2.0]:.3f} m/s, at 0.8 m {speeds[0.8]:.3f} m/s (protective {zones.protective_m:.2f} m)")
    assert states[2.0] is State.EXECUTING and 0.02 < speeds[2.0] < 0.15  # slowly
    assert speeds[3.0] > speeds[2.0]
    assert states[0.8] is State.ESTOP and speeds[0.8] == 0.0  # the reset was refused: never moved


def test_a_person_walking_in_from_5_m_slows_the_base_monotonically_and_stops_it_in_time() -> None:
    h, source = _start(5.0)
    zones = separation_distances(h.cfg.proximity, h.cfg.can.limits)
    assert zones.ssm is not None
    try:
        source.hand = POINT_N
        h.run_until(lambda r: r.result.state is State.EXECUTING)
        h.run_ticks(100)  # up to the twist's speed: 0.3 m/s, unlimited at 5 m
        walk = 0.8  # m/s towards the robot, below ISO 13855's 1.6 m/s the terms assume
        commands, trace = [], []
        while source.distance_m is not None and source.distance_m > 0.5:
            (rec,) = h.run_ticks(1)
            commands.append(rec.result.command.linear)
            trace.append((source.distance_m, _wheel_mps(h), rec.result.state))
            source.distance_m -= walk * h.loop.period_s
    finally:
        h.close()
    # the limit never rises while the person nears, and ends at zero
    assert all(b <= a + 1e-9 for a, b in itertools.pairwise(commands)), commands
    assert commands[0] == pytest.approx(0.3) and commands[-1] == 0.0
    # while it moves, the base can still stop before reaching the person: its real speed's
    # protective separation distance (less the one tick it lags) fits the true distance
    lag = zones.ssm.human_speed_mps * h.loop.period_s
    assert all(zones.ssm.distance_at(v) <= d + lag + 1e-6 for d, v, _ in trace if v > 0.0), trace
    stopped_at = next(d for d, v, _ in trace if v == 0.0)
    latched_at = next(d for d, _, s in trace if s is State.ESTOP)
    print(f"walk-in at {walk} m/s: standstill at {stopped_at:.2f} m, protective stop latched at "
          f"{latched_at:.2f} m (Sp(0) = {zones.protective_m:.2f} m)")
    assert stopped_at >= zones.protective_m - 0.3  # standstill around Sp(0), long before contact
    assert trace[-1][1] == 0.0 and trace[-1][2] is State.ESTOP
