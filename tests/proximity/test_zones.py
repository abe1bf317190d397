"""ISO/TS 15066 speed and separation monitoring, the explicit zones' ramp and the zone of a distance."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from supervisor.config.drives import MotionLimits
from supervisor.config.proximity import CameraConfig, ProximityConfig, ZoneMode
from supervisor.core.zones import Zone, effective_separation, separation_distances, speed_scale, zone_of
from supervisor.vocabulary import PersonEvidence

ISO = ProximityConfig.model_validate(
    {
        "mode": "iso_ts_15066",
        "warning_margin_m": 1.0,
        "min_speed_scale": 0.25,
        "separation": {
            "human_speed_mps": 1.6,
            "pipeline_latency_s": 0.10,
            "control_period_s": 0.02,
            "bus_latency_s": 0.0,
            "robot_max_speed_mps": 1.0,
            "robot_deceleration_mps2": 2.0,
            "intrusion_distance_m": 0.5,
            "human_uncertainty_m": 0.1,
            "robot_uncertainty_m": 0.05,
        },
    }
)


def test_iso_terms_by_hand() -> None:
    # Tr = 0.10 + 0.02 + 0 = 0.12 s; Ts = 1.0 / 2.0 = 0.5 s at full speed
    # Sh = 1.6 * 0.62 = 0.992; Sr = 1.0 * 0.12 = 0.12; Ss = 1 / 4 = 0.25
    # Sp(1.0) = 0.992 + 0.12 + 0.25 + 0.5 + 0.1 + 0.05 = 2.012: beyond it, full speed
    # Sp(0) = 1.6 * 0.12 + 0.5 + 0.1 + 0.05 = 0.842: the protective distance (no motion inside)
    zones = separation_distances(ISO)
    assert zones.terms is not None
    assert zones.terms.reaction_time_s == pytest.approx(0.12)
    assert zones.terms.stopping_time_s == pytest.approx(0.5)
    assert zones.terms.human_m == pytest.approx(0.992)
    assert zones.terms.robot_reaction_m == pytest.approx(0.12)
    assert zones.terms.robot_stopping_m == pytest.approx(0.25)
    assert zones.terms.total_m == pytest.approx(2.012)
    assert zones.full_speed_m == pytest.approx(2.012)
    assert zones.protective_m == pytest.approx(0.842)
    assert zones.warning_m == pytest.approx(3.012)
    assert zones.mode is ZoneMode.ISO_TS_15066


def test_allowed_speed_by_hand() -> None:
    # at 1.5 m: Sp(v) - Sp(0) = v²/4 + v (0.12 + 1.6/2) = 1.5 - 0.842 = 0.658
    # v = (-0.92 + sqrt(0.92² + 0.658)) / 0.5 = (-0.92 + 1.22654) / 0.5 = 0.6131 m/s
    zones = separation_distances(ISO)
    assert zones.ssm is not None
    assert zones.ssm.allowed_speed(1.5) == pytest.approx(0.6131, abs=1e-4)
    assert zones.ssm.distance_at(zones.ssm.allowed_speed(1.5)) == pytest.approx(1.5)
    assert speed_scale(1.5, zones) == pytest.approx(0.6131, abs=1e-4)  # of robot_max_speed 1.0
    assert speed_scale(1.5, zones, speed_mps=0.3) == 1.0  # a slow twist is not limited there


def test_the_slower_ramp_brakes_the_speed_limit() -> None:
    # the base slows through its controlled-stop ramp: a softer ramp than robot_deceleration_mps2
    # is what the speed limit must assume
    soft = separation_distances(ISO, MotionLimits(stop_deceleration_mps2=0.5))
    hard = separation_distances(ISO, MotionLimits(stop_deceleration_mps2=5.0))
    assert soft.ssm is not None and hard.ssm is not None
    assert soft.ssm.deceleration_mps2 == 0.5 and hard.ssm.deceleration_mps2 == 2.0
    assert soft.full_speed_m > hard.full_speed_m
    assert soft.ssm.allowed_speed(1.5) < hard.ssm.allowed_speed(1.5)


def test_faster_robot_or_slower_pipeline_needs_more_room() -> None:
    base = separation_distances(ISO)

    def with_term(**term: float) -> ProximityConfig:
        return ISO.model_copy(update={"separation": ISO.separation.model_copy(update=term)})

    faster, slower = with_term(robot_max_speed_mps=1.5), with_term(pipeline_latency_s=0.3)
    assert separation_distances(faster).full_speed_m > base.full_speed_m
    assert separation_distances(slower).protective_m > base.protective_m


def test_explicit_mode_uses_the_given_radii() -> None:
    cfg = ProximityConfig(mode=ZoneMode.EXPLICIT, protective_distance_m=0.8, warning_distance_m=2.0)
    zones = separation_distances(cfg)
    assert (zones.protective_m, zones.warning_m, zones.terms, zones.ssm) == (0.8, 2.0, None, None)
    assert "explicit" in zones.describe()


def test_explicit_warning_must_lie_beyond_protective() -> None:
    with pytest.raises(ValidationError, match="warning_distance_m"):
        ProximityConfig(mode=ZoneMode.EXPLICIT, protective_distance_m=2.0, warning_distance_m=1.5)


def test_describe_names_every_term() -> None:
    text = separation_distances(ISO).describe()
    terms = ("protective 0.84 m", "warning 3.01 m", "limited below 2.01 m", "Sh 0.99", "Sr 0.12",
             "Ss 0.25", "C 0.50", "Zd 0.10")  # fmt: skip
    for term in (*terms, "Zr 0.05"):
        assert term in text
    assert separation_distances(ISO).as_dict()["terms"] == {
        "Tr_s": 0.12, "Ts_s": 0.5, "Sh_m": 0.992, "Sr_m": 0.12, "Ss_m": 0.25,
        "C_m": 0.5, "Zd_m": 0.1, "Zr_m": 0.05,
    }


EXPLICIT = ProximityConfig(mode=ZoneMode.EXPLICIT, protective_distance_m=2.012, warning_distance_m=3.012,
                           min_speed_scale=0.25)  # fmt: skip


@pytest.mark.parametrize(
    ("distance", "expected"),
    [
        (None, 1.0),  # nobody in view
        (10.0, 1.0),
        (3.012, 1.0),  # at the warning distance
        (2.512, 0.25 + 0.75 * 0.5),  # half-way
        (2.013, 0.25 + 0.75 * 0.001),
        (2.012, 0.0),  # the protective boundary itself stops
        (0.5, 0.0),
    ],
)
def test_explicit_speed_scale_ramp(distance: float | None, expected: float) -> None:
    assert speed_scale(distance, separation_distances(EXPLICIT)) == pytest.approx(expected, abs=1e-9)


@given(st.floats(0.0, 10.0), st.floats(0.0, 10.0))
def test_ssm_speed_never_rises_as_a_person_nears_and_always_fits(near: float, far: float) -> None:
    zones = separation_distances(ISO)
    assert zones.ssm is not None
    near, far = min(near, far), max(near, far)
    v_near, v_far = zones.ssm.allowed_speed(near), zones.ssm.allowed_speed(far)
    assert 0.0 <= v_near <= v_far <= zones.ssm.max_speed_mps
    if v_near > 0.0:  # what is allowed stops in time: Sp(v) fits the separation
        assert zones.ssm.distance_at(v_near) <= near + 1e-9
    if near <= zones.protective_m:
        assert v_near == 0.0


def test_effective_separation_takes_uncertainty_beyond_zd_and_age_beyond_the_latency() -> None:
    zones = separation_distances(ISO)  # Zd 0.1 m, pipeline latency 0.1 s, vh 1.6 m/s
    person = PersonEvidence(distance_m=2.0, uncertainty_m=0.2)
    # 2 sigma = 0.4 m, Zd covers 0.1 of it; 0.3 s old is 0.2 s beyond the latency: 0.32 m walked
    assert effective_separation((person,), 0.3, zones) == pytest.approx(2.0 - 0.3 - 0.32)
    assert effective_separation((person,), 0.05, zones) == pytest.approx(1.7)
    assert effective_separation((), 0.0, zones) is None
    assert effective_separation((PersonEvidence(float("nan")),), 0.0, zones) == 0.0


def test_zone_of() -> None:
    zones = separation_distances(ISO)
    assert [zone_of(d, zones) for d in (0.5, 0.842, 2.5, 3.012, 9.0)] == [
        Zone.PROTECTIVE, Zone.PROTECTIVE, Zone.WARNING, Zone.CLEAR, Zone.CLEAR,
    ]


def test_default_config_is_iso_and_ordered() -> None:
    zones = separation_distances(ProximityConfig())
    assert zones.mode is ZoneMode.ISO_TS_15066
    assert 0.0 < zones.protective_m < zones.warning_m


def test_camera_needs_exactly_one_intrinsic() -> None:
    with pytest.raises(ValidationError, match="exactly one of focal_length_px and horizontal_fov_deg"):
        CameraConfig(focal_length_px=900.0)
    with pytest.raises(ValidationError, match="exactly one"):
        CameraConfig(horizontal_fov_deg=None)
    assert CameraConfig(focal_length_px=900.0, horizontal_fov_deg=None).focal_length_px == 900.0


def test_unknown_key_is_refused() -> None:
    with pytest.raises(ValidationError, match="extra"):
        ProximityConfig.model_validate({"separation": {"human_speed": 1.6}})
