"""Configs that defeat the safety design are refused (issue 10, item 8), each with its reason.

Every case is one the adversarial test found accepted; each names the YAML line it is about.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from supervisor.errors import ConfigError
from supervisor.files.config_file import default_config_path, load_config


def errors_of(tmp_path: Path, text: str) -> list[str]:
    path = tmp_path / "c.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    return [e.replace(str(path), "c.yaml") for e in info.value.errors]


REFUSED = [
    pytest.param("gestures:\n  open_palm: {action: stop}\n",
                 "c.yaml:1: gestures: no gesture is mapped to estop", id="no-estop"),
    pytest.param("gestures:\n  open_palm: {action: estop, hold_s: 0, min_confidence: 0.995}\n",
                 "c.yaml:2: gestures.open_palm.min_confidence: 0.995 makes the estop gesture practically "
                 "unreachable", id="estop-unreachable"),
    pytest.param("gestures:\n  thumbs_up: {action: reset, hold_s: 0.2, min_confidence: 0.9}\n",
                 "c.yaml:2: gestures.thumbs_up.hold_s: 0.2 s: a reset must be held at least 1 s",
                 id="reset-short-hold"),
    pytest.param("gestures:\n  thumbs_up: {action: reset, hold_s: 2.0, min_confidence: 0.3}\n",
                 "c.yaml:2: gestures.thumbs_up.min_confidence: 0.3: a reset must be seen with at least 0.5",
                 id="reset-low-confidence"),
    pytest.param("proximity:\n  mode: explicit\n  protective_distance_m: 0.01\n  warning_distance_m: 0.02\n",
                 "c.yaml:3: proximity.protective_distance_m: 0.01 m is below the ISO/TS 15066 separation "
                 "distance 2.52 m", id="explicit-zone-too-small"),
    pytest.param("proximity:\n  separation:\n    human_speed_mps: 0.01\n",
                 "c.yaml:3: proximity.separation.human_speed_mps: 0.01 understates the separation distance "
                 "(must be >= 1.6", id="human-speed"),
    pytest.param("proximity:\n  separation:\n    intrusion_distance_m: 0\n",
                 "c.yaml:3: proximity.separation.intrusion_distance_m: 0 understates", id="intrusion"),
    pytest.param("proximity:\n  separation:\n    pipeline_latency_s: 0\n",
                 "c.yaml:3: proximity.separation.pipeline_latency_s: 0 understates", id="zero-latency"),
    pytest.param("proximity:\n  separation:\n    bus_latency_s: 0\n",
                 "c.yaml:3: proximity.separation.bus_latency_s: 0 understates", id="zero-bus-latency"),
    pytest.param("proximity:\n  separation:\n    robot_deceleration_mps2: 50\n",
                 "c.yaml:3: proximity.separation.robot_deceleration_mps2: 50 understates the separation "
                 "distance (must be <= 9.81", id="deceleration"),
    pytest.param("gestures:\n  pointing:\n    directions:\n      W: {linear: 0.0, angular: 10.0}\n"
                 + "".join(f"      {d}: disabled\n" for d in ("N", "NE", "E", "SE", "S", "SW", "NW"))
                 + "control:\n  max_angular_radps: 10.0\n",
                 "c.yaml:4: gestures.pointing.directions.W.angular: 10 rad/s with 0 m/s drives the outer "
                 "wheel at 2.00 m/s on a 0.4 m track", id="wheel-speed"),
    pytest.param("can:\n  wheel_radius_m: 0.0000001\n",
                 "c.yaml:2: can.wheel_radius_m: 1e-07 m: the fastest wheel speed", id="int32-velocity"),
    pytest.param("can:\n  standstill_counts_per_s: 1000000\n",
                 "c.yaml:2: can.standstill_counts_per_s: 1000000 counts/s is 12.3 m/s", id="standstill"),
    pytest.param("can:\n  drive_heartbeat_timeout_s: 10\n",
                 "c.yaml:2: can.drive_heartbeat_timeout_s: 10 s is too long for a watchdog (a silent drive "
                 "goes unnoticed this long: 5.0 m at 0.5 m/s; at most 1 s",
                 id="drive-heartbeat-timeout"),
    pytest.param("control:\n  hand_lost_timeout_s: 5\n  max_duration_s: 30\n",
                 "c.yaml:2: control.hand_lost_timeout_s: 5 s is too long for a watchdog", id="hand-lost"),
    pytest.param("can:\n  supervisor_heartbeat_period_s: 0.3\n  drive_heartbeat_timeout_s: 0.5\n",
                 "c.yaml:2: can.supervisor_heartbeat_period_s: 0.3 s: the drives' watchdog (0.2 s) needs "
                 "two heartbeats", id="heartbeat-slower-than-watchdog"),
    pytest.param("can:\n  reset_panel_frame_id: 0x401\n",
                 "c.yaml:1: can: reset_panel_frame_id 0x401 collides with CANopen rpdo3 of the left drive",
                 id="reset-panel-on-rpdo3"),
    pytest.param("can:\n  reset_panel_frame_id: 0x482\n",
                 "c.yaml:1: can: reset_panel_frame_id 0x482 collides with CANopen tpdo4 of the right drive",
                 id="reset-panel-on-tpdo4"),
    pytest.param("perception:\n  pose: {enabled: false}\n",
                 "c.yaml:2: perception.pose.enabled: false turns person detection off", id="no-pose"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "expected"), REFUSED)
def test_a_config_that_defeats_the_safety_design_is_refused_with_its_reason(
    tmp_path: Path, text: str, expected: str
) -> None:
    errors = errors_of(tmp_path, text)

    assert any(e.startswith(expected) for e in errors), errors


def test_the_reference_config_is_within_every_bound() -> None:
    load_config(default_config_path())


def test_no_person_detection_is_accepted_only_acknowledged_and_check_config_prints_it(tmp_path: Path) -> None:
    reason = "a SICK microScan3 on the bumper cuts the drives' STO"
    path = tmp_path / "c.yaml"
    text = f"perception:\n  pose: {{enabled: false}}\nacknowledge:\n  no_person_detection: {reason}\n"
    path.write_text(text, encoding="utf-8")
    stray = tmp_path / "stray.yaml"
    stray.write_text(f"acknowledge:\n  no_person_detection: {reason}\n", encoding="utf-8")

    cfg = load_config(path)
    run = subprocess.run([sys.executable, "-m", "supervisor", "check-config", str(path)],
                         capture_output=True, text=True, timeout=60, check=False)  # fmt: skip

    assert cfg.acknowledge.no_person_detection == reason
    assert run.returncode == 0 and f"ACKNOWLEDGED no_person_detection: {reason}" in run.stdout
    with pytest.raises(ConfigError, match="acknowledges something that is not configured"):
        load_config(stray)


def test_long_watchdogs_only_with_their_acknowledgement(tmp_path: Path) -> None:
    slow = "can:\n  drive_heartbeat_timeout_s: 3.0\n"
    path = tmp_path / "rig.yaml"
    path.write_text(slow + "acknowledge:\n  long_watchdogs: the vcan VM runs 15x slower\n", encoding="utf-8")

    assert load_config(path).can.drive_heartbeat_timeout_s == 3.0
    assert any("acknowledge.long_watchdogs permits it" in e for e in errors_of(tmp_path, slow))
