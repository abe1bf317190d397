"""The whole configuration: one section model per module (owner module named in each)."""

from __future__ import annotations

from pydantic import Field

from supervisor.config.acknowledge import Acknowledgements
from supervisor.config.base import StrictModel
from supervisor.config.can import CanConfig
from supervisor.config.control import ControlConfig
from supervisor.config.daemon import DaemonConfig
from supervisor.config.gestures import GesturesConfig, Twist
from supervisor.config.heartbeats import heartbeat_conflicts
from supervisor.config.live_view import LiveViewConfig
from supervisor.config.perception import PerceptionConfig
from supervisor.config.proximity import ProximityConfig
from supervisor.config.recorder import RecorderConfig
from supervisor.config.ros2 import Ros2Config


class SupervisorConfig(StrictModel):
    """Root of ``config/default.yaml``."""

    gestures: GesturesConfig = Field(default_factory=GesturesConfig)
    control: ControlConfig = Field(default_factory=ControlConfig)
    proximity: ProximityConfig = Field(default_factory=ProximityConfig)
    perception: PerceptionConfig = Field(default_factory=PerceptionConfig)
    can: CanConfig = Field(default_factory=CanConfig)
    daemon: DaemonConfig = Field(default_factory=DaemonConfig)
    ros2: Ros2Config = Field(default_factory=Ros2Config)
    recorder: RecorderConfig = Field(default_factory=RecorderConfig)
    live_view: LiveViewConfig = Field(default_factory=LiveViewConfig)
    acknowledge: Acknowledgements = Field(default_factory=Acknowledgements)


# a cross-field problem: where it is reported, what is wrong, and the other settings it is
# between (the loader says for each whether the file gave it or it is the default)
Conflict = tuple[tuple[str | int, ...], str, tuple[tuple[str | int, ...], ...]]


def cross_section_errors(cfg: SupervisorConfig) -> list[Conflict]:
    """Checks that span sections: the ISO/TS 15066 terms must describe the robot as configured.

    A protective distance computed for a faster control loop or a slower robot than the one
    configured would be too small, so both are errors, located at the separation term. They hold
    in both zone modes: explicit zones are cross-checked against the same terms
    (:mod:`supervisor.config.safety_design`).

    The braking deceleration the stopping distance assumes must not exceed the quick stop
    deceleration the drives are configured with (0x6085).

    Returns:
        (YAML path, message, the other YAML paths involved) per violation; empty when consistent.
    """
    sep = cfg.proximity.separation
    where = ("proximity", "separation")
    errors: list[Conflict] = []
    if sep.control_period_s + 1e-9 < cfg.control.period_s:
        errors.append((
            (*where, "control_period_s"),
            f"{sep.control_period_s:g} s is shorter than the control period "
            f"{cfg.control.period_s:g} s (1 / control.rate_hz {cfg.control.rate_hz:g}): "
            f"set it to at least {cfg.control.period_s:g}",
            (("control", "rate_hz"),),
        ))
    speeds: dict[tuple[str | int, ...], float] = {
        ("gestures", "pointing", "directions", d.value, "linear"): abs(b.linear)
        for d, b in cfg.gestures.pointing.directions.items()
        if isinstance(b, Twist)
    }
    speeds["control", "home", "max_linear_mps"] = cfg.control.home.max_linear_mps
    fastest = max(speeds.values())
    if sep.robot_max_speed_mps + 1e-9 < fastest:
        errors.append((
            (*where, "robot_max_speed_mps"),
            f"{sep.robot_max_speed_mps:g} m/s is below the fastest configured linear speed "
            f"{fastest:g} m/s (pointing twists, control.home.max_linear_mps)",
            tuple(loc for loc, speed in speeds.items() if speed > sep.robot_max_speed_mps + 1e-9),
        ))
    quick_stop = cfg.can.limits.quick_stop_deceleration_mps2
    if sep.robot_deceleration_mps2 > quick_stop + 1e-9:
        errors.append((
            (*where, "robot_deceleration_mps2"),
            f"{sep.robot_deceleration_mps2:g} m/s² is more than the drives brake in a quick stop "
            f"(can.limits.quick_stop_deceleration_mps2 {quick_stop:g}): the stopping distance "
            "would be too short",
            (("can", "limits", "quick_stop_deceleration_mps2"),),
        ))
    errors += heartbeat_conflicts(cfg.can, cfg.control.period_s)  # the periods the loop can keep
    errors += _degrade_conflicts(cfg)
    return errors


def _degrade_conflicts(cfg: SupervisorConfig) -> list[Conflict]:
    """The degrade governor must hold perception to what the envelope and the core assume."""
    degrade = cfg.perception.degrade
    where = ("perception", "degrade")
    errors: list[Conflict] = []
    latency = cfg.proximity.separation.pipeline_latency_s
    if degrade.behind_latency_s is not None and degrade.behind_latency_s > latency + 1e-9:
        errors.append(
            (
                (*where, "behind_latency_s"),
                f"{degrade.behind_latency_s:g} s is more than the latency the protective distance assumes "
                f"(proximity.separation.pipeline_latency_s {latency:g} s): perception that late would "
                f"not count as behind; set it to at most {latency:g}",
                (("proximity", "separation", "pipeline_latency_s"),),
            )
        )
    stale = cfg.control.evidence_stale_timeout_s
    if 2.0 / degrade.pose_floor_hz > stale + 1e-9:  # two pose periods: a pose result may be late once
        errors.append(
            (
                (*where, "pose_floor_hz"),
                f"{degrade.pose_floor_hz:g} Hz: at the floor two pose periods "
                f"({2.0 / degrade.pose_floor_hz:.2f} s) "
                f"outlast control.evidence_stale_timeout_s {stale:g} s, so the floor itself would go stale; "
                f"set it to at least {2.0 / stale:g}",
                (("control", "evidence_stale_timeout_s"),),
            )
        )
    return errors
