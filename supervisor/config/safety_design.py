"""Configs that defeat the safety design: refused, or accepted only with a named acknowledgement.

Every field has its own range in its section model. This module checks what only the whole
config can tell: that a stop is reachable, a reset deliberate, a zone large enough for the
robot's speed, a watchdog meaningful, the drive arithmetic sound (issue 10, item 8). Each message
says why. Two settings are allowed against the design with a named acknowledgement giving the
reason, which ``check-config`` prints: person detection off (``acknowledge.no_person_detection``)
and watchdogs beyond their bounds (``acknowledge.long_watchdogs``, for a slow test rig).

Pure: config values in, ``(YAML path, message)`` out.
"""

from __future__ import annotations

import math

from supervisor.config.gestures import Twist
from supervisor.config.proximity import ZoneMode, separation_terms
from supervisor.config.schema import SupervisorConfig
from supervisor.vocabulary import Gesture, GestureAction

Problem = tuple[tuple[str | int, ...], str]

# an estop gesture must stay reachable: a clearly open palm reads 0.8-0.95, rarely more
MAX_ESTOP_MIN_CONFIDENCE = 0.99
# a reset must be deliberate: held at least a second, and clearly seen
MIN_RESET_HOLD_S = 1.0
MIN_RESET_CONFIDENCE = 0.5
# ISO 13855 human terms: walking speed 1.6 m/s, reach C = 0.85 m; a camera pipeline needs at
# least one frame (30 fps) and a bus at least one frame time; no wheeled base brakes beyond 1 g
MIN_HUMAN_SPEED_MPS = 1.6
MIN_INTRUSION_DISTANCE_M = 0.85
MIN_PIPELINE_LATENCY_S = 1.0 / 30.0
MIN_BUS_LATENCY_S = 0.001
MAX_DECELERATION_MPS2 = 9.81
# the target velocity (0x60FF) is an int32; "standstill" must mean standing still
INT32_MAX = 2**31 - 1
MAX_STANDSTILL_MPS = 0.01
# a watchdog longer than this is no watchdog: at 0.5 m/s the robot travels 0.5 m in 1 s
# (acknowledge.long_watchdogs permits more, for a test rig in a slow emulator)
WATCHDOG_LIMITS: dict[tuple[str, str], tuple[float, str]] = {
    ("control", "hand_lost_timeout_s"): (1.0, "the robot keeps moving this long after the hand is gone"),
    ("control", "evidence_stale_timeout_s"): (1.0, "the robot keeps moving this long on frozen evidence"),
    ("can", "drive_heartbeat_timeout_s"): (1.0, "a silent drive goes unnoticed this long"),
    ("can", "drive_feedback_timeout_s"): (1.0, "a drive's state is unknown this long"),
    ("can", "quick_stop_confirm_timeout_s"): (0.5, "a drive that ignores a quick stop is found this late"),
    ("can", "stop_timeout_s"): (2.0, "a drive that does not brake in a stop is found this late"),
    ("perception", "camera_timeout_s"): (1.0, "a camera that stopped delivering is found this late"),
}
# a drive's own dead-man (CiA 301 consumer heartbeat 0x1016 / RPDO deadline 0x1400:05): how long
# it runs on by itself when the supervisor dies; the same bound as any watchdog
MAX_DEAD_MAN_MS = 1000
DEAD_MAN_KEYS = ("consumer_heartbeat_ms", "rpdo_deadline_ms")
# the drives' own watchdog on the SupervisorHeartbeat (hil/drive_sim; configure a real drive's
# command timeout the same): two heartbeats must fit into it, so one lost frame does not stop it
DRIVE_WATCHDOG_S = 0.2


def acknowledged(cfg: SupervisorConfig) -> list[str]:
    """The acknowledgements in force, one line each (for ``check-config`` and ``run``)."""
    ack = cfg.acknowledge
    lines = [f"no_person_detection: {ack.no_person_detection}"] if ack.no_person_detection else []
    return lines + ([f"long_watchdogs: {ack.long_watchdogs}"] if ack.long_watchdogs else [])


def safety_design_problems(cfg: SupervisorConfig) -> list[Problem]:
    """Every way ``cfg`` defeats the safety design; empty when it does not."""
    return [*_gesture_problems(cfg), *_zone_problems(cfg), *_motion_problems(cfg),
            *_watchdog_problems(cfg), *_acknowledgement_problems(cfg)]  # fmt: skip


def _gesture_problems(cfg: SupervisorConfig) -> list[Problem]:
    problems: list[Problem] = []
    bound = [(g, b) for g in Gesture if (b := cfg.gestures.binding(g)) is not None]
    if not any(b.action is GestureAction.ESTOP for _, b in bound):
        problems.append((("gestures",), "no gesture is mapped to estop: an operator must always be "
                                        "able to stop the robot by hand"))  # fmt: skip
    for gesture, binding in bound:
        where = ("gestures", gesture.value)
        if binding.action is GestureAction.ESTOP and binding.min_confidence >= MAX_ESTOP_MIN_CONFIDENCE:
            problems.append(((*where, "min_confidence"), f"{binding.min_confidence} makes the estop "
                             f"gesture practically unreachable (must be < {MAX_ESTOP_MIN_CONFIDENCE})"))
        if binding.action is GestureAction.RESET and binding.hold_s < MIN_RESET_HOLD_S:
            problems.append(((*where, "hold_s"), f"{binding.hold_s} s: a reset must be held at least "
                             f"{MIN_RESET_HOLD_S:g} s, so that a passing hand cannot clear an e-stop"))
        if binding.action is GestureAction.RESET and binding.min_confidence < MIN_RESET_CONFIDENCE:
            problems.append(((*where, "min_confidence"), f"{binding.min_confidence}: a reset must be "
                             f"seen with at least {MIN_RESET_CONFIDENCE} confidence"))
    return problems


def _zone_problems(cfg: SupervisorConfig) -> list[Problem]:
    sep = cfg.proximity.separation
    where = ("proximity", "separation")
    problems: list[Problem] = []
    for name, value, limit, above, why in (
        ("human_speed_mps", sep.human_speed_mps, MIN_HUMAN_SPEED_MPS, True, "ISO 13855 walking speed"),
        ("intrusion_distance_m", sep.intrusion_distance_m, MIN_INTRUSION_DISTANCE_M, True,
         "ISO 13855 reach"),
        ("pipeline_latency_s", sep.pipeline_latency_s, MIN_PIPELINE_LATENCY_S, True,
         "a camera pipeline needs at least one frame"),
        ("bus_latency_s", sep.bus_latency_s, MIN_BUS_LATENCY_S, True, "a stop frame takes time on the bus"),
        ("robot_deceleration_mps2", sep.robot_deceleration_mps2, MAX_DECELERATION_MPS2, False,
         "no wheeled base brakes harder than 1 g"),
    ):  # fmt: skip
        if (value < limit) if above else (value > limit):
            bound = f">= {limit:.3g}" if above else f"<= {limit:.3g}"
            problems.append(((*where, name), f"{value:g} understates the separation distance "
                             f"(must be {bound}: {why})"))  # fmt: skip
    if cfg.proximity.mode is ZoneMode.EXPLICIT:
        required = separation_terms(sep).total_m
        if cfg.proximity.protective_distance_m < required:
            problems.append((("proximity", "protective_distance_m"),
                             f"{cfg.proximity.protective_distance_m:g} m is below the ISO/TS 15066 "
                             f"separation distance {required:.2f} m that proximity.separation gives "
                             "for this robot (explicit zones may only be larger)"))  # fmt: skip
    if not cfg.perception.pose.enabled and not cfg.acknowledge.no_person_detection:
        problems.append((("perception", "pose", "enabled"),
                         "false turns person detection off (nobody is ever in the protective zone): "
                         "allowed only with acknowledge.no_person_detection saying what detects "
                         "people instead"))  # fmt: skip
    return problems


def _motion_problems(cfg: SupervisorConfig) -> list[Problem]:
    can = cfg.can
    half_track = can.track_width_m / 2.0
    v_max = cfg.proximity.separation.robot_max_speed_mps
    problems: list[Problem] = []
    twists: list[tuple[tuple[str | int, ...], Twist]] = [
        (("gestures", "pointing", "directions", d.value, "angular"), t)
        for d, t in cfg.gestures.pointing.directions.items() if isinstance(t, Twist)
    ]  # fmt: skip
    home = cfg.control.home
    twists.append((("control", "home", "max_angular_radps"),
                   Twist(linear=home.max_linear_mps, angular=home.max_angular_radps)))  # fmt: skip
    for where, twist in twists:
        wheel = abs(twist.linear) + abs(twist.angular) * half_track
        if wheel > v_max + 1e-9:
            problems.append((where, f"{twist.angular:g} rad/s with {twist.linear:g} m/s drives the outer "
                             f"wheel at {wheel:.2f} m/s on a {can.track_width_m:g} m track, faster than "
                             f"proximity.separation.robot_max_speed_mps ({v_max:g} m/s)"))  # fmt: skip
    counts_per_m = can.gear_ratio * can.counts_per_turn / (2.0 * math.pi * can.wheel_radius_m)
    fastest_wheel = cfg.control.max_linear_mps + cfg.control.max_angular_radps * half_track
    if fastest_wheel * counts_per_m > INT32_MAX:
        problems.append((("can", "wheel_radius_m"), f"{can.wheel_radius_m:g} m: the fastest wheel speed "
                         f"({fastest_wheel:.2f} m/s) is {fastest_wheel * counts_per_m:.3g} counts/s, "
                         "beyond the drives' int32 target velocity"))  # fmt: skip
    standstill = can.standstill_counts_per_s / counts_per_m
    if standstill > MAX_STANDSTILL_MPS:
        problems.append((("can", "standstill_counts_per_s"), f"{can.standstill_counts_per_s} counts/s is "
                         f"{standstill:.3g} m/s at the wheel: 'standstill' must be at most "
                         f"{MAX_STANDSTILL_MPS} m/s"))  # fmt: skip
    return problems


def _dead_man_problems(cfg: SupervisorConfig) -> list[Problem]:
    """Each drive's dead-man period beyond its bound, with what it means in seconds and metres."""
    v = cfg.proximity.separation.robot_max_speed_mps
    problems: list[Problem] = []
    for side in ("left", "right"):
        setup = getattr(cfg.can, f"{side}_drive")
        for key in DEAD_MAN_KEYS:
            ms = getattr(setup, key)
            if ms > MAX_DEAD_MAN_MS:
                s = ms / 1000.0
                problems.append((("can", f"{side}_drive", key),
                                 f"{ms}: if the supervisor dies the base runs on for {s:g} s ({v * s:.1f} m "
                                 f"at {v:g} m/s) before this drive's dead-man stops it; at most "
                                 f"{MAX_DEAD_MAN_MS} ms (acknowledge.long_watchdogs permits more, e.g. on "
                                 "a slow test rig)"))  # fmt: skip
    return problems


def _watchdog_problems(cfg: SupervisorConfig) -> list[Problem]:
    problems: list[Problem] = []
    v = cfg.proximity.separation.robot_max_speed_mps
    long = [((section, name), value, limit, why)
            for (section, name), (limit, why) in WATCHDOG_LIMITS.items()
            if (value := getattr(getattr(cfg, section), name)) > limit]  # fmt: skip
    dead_men = _dead_man_problems(cfg)
    if not cfg.acknowledge.long_watchdogs:
        problems += [(where, f"{value:g} s is too long for a watchdog ({why}: {value * v:.1f} m at "
                      f"{v:g} m/s; at most {limit:g} s; acknowledge.long_watchdogs permits it, e.g. on "
                      "a slow test rig)")
                     for where, value, limit, why in long]  # fmt: skip
        problems += dead_men
    elif not long and not dead_men:
        problems.append((("acknowledge", "long_watchdogs"), "acknowledges something that is not "
                         "configured (every watchdog is within its bound); remove it"))  # fmt: skip
    period = cfg.can.supervisor_heartbeat_period_s
    if period > DRIVE_WATCHDOG_S / 2:
        problems.append((("can", "supervisor_heartbeat_period_s"), f"{period:g} s: the drives' watchdog "
                         f"({DRIVE_WATCHDOG_S:g} s) needs two heartbeats within it (at most "
                         f"{DRIVE_WATCHDOG_S / 2:g} s)"))  # fmt: skip
    return problems


def _acknowledgement_problems(cfg: SupervisorConfig) -> list[Problem]:
    if cfg.acknowledge.no_person_detection and cfg.perception.pose.enabled:
        return [(("acknowledge", "no_person_detection"),
                 "acknowledges something that is not configured (perception.pose.enabled is true); "
                 "remove it")]  # fmt: skip
    return []
