"""The safety envelope (issue 21): every config the issue found accepted is refused, naming the key
and the consequence in seconds and metres; the shipped default lies inside with its margins; the
real drive (ADI AGV, EDS in ../shared/devices) is modelled from its EDS, not assumed; ``run``
and a reload refuse exactly what ``check-config`` refuses."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from hil.devices import ADI_FIRMWARE_EDS, device_eds
from supervisor.actuation.drive_capabilities import drive_models
from supervisor.cli import main
from supervisor.config.schema import SupervisorConfig
from supervisor.daemon.config_checks import envelope_of, load_checked_config
from supervisor.daemon.services import load_config_here
from supervisor.errors import ConfigError
from supervisor.files.config_file import default_config_path, load_config
from supervisor.safety.drive_model import DriveModel
from supervisor.safety.envelope import compute_envelope
from supervisor.safety.gesture_step import time_to_act
from supervisor.vocabulary import Gesture

BODY_AT_MAXIMUM = (
    "{shoulder_width_m: 1.0, hip_width_m: 1.0, torso_length_m: 1.5, upper_arm_m: 1.0, "
    "forearm_m: 1.0, thigh_m: 1.5, shank_m: 1.5, eye_distance_m: 0.2, ear_distance_m: 0.4, "
    "ear_to_shoulder_m: 0.5, scale_sigma: 0.5}"
)

# the issue's table, row by row: (YAML, the refusal that must be among the errors)
ISSUE_ROWS = [
    pytest.param(
        "can:\n  left_drive: {consumer_heartbeat_ms: 60000}\n",
        "c.yaml:2: can.left_drive.consumer_heartbeat_ms: 60000: if the supervisor dies the base runs "
        "on for 60 s (30.0 m at 0.5 m/s) before this drive's dead-man stops it; at most 1000 ms",
        id="consumer-heartbeat-60s",
    ),
    pytest.param(
        "can:\n  left_drive: {consumer_heartbeat_ms: 0, rpdo_deadline_ms: 60000}\n",
        "c.yaml:2: can.left_drive.rpdo_deadline_ms: 60000: if the supervisor dies the base runs on "
        "for 60 s (30.0 m at 0.5 m/s)",
        id="rpdo-deadline-60s",
    ),
    pytest.param(
        "can:\n  limits: {stop_deceleration_mps2: 0.001}\n  stop_timeout_s: 30\n",
        "c.yaml:2: can.limits.stop_deceleration_mps2: 0.001 m/s²: when the hand is lost (or STOP "
        "shown) the base rolls on for 30.6 s (14.79 m at 0.5 m/s) before standstill; at most 2 s",
        id="stop-deceleration",
    ),
    pytest.param(
        "can:\n  limits: {stop_deceleration_mps2: 0.001}\n  stop_timeout_s: 30\n",
        "c.yaml:3: can.stop_timeout_s: 30 s is too long for a watchdog (a drive that does not brake "
        "in a stop is found this late: 15.0 m at 0.5 m/s; at most 2 s",
        id="stop-timeout",
    ),
    pytest.param(
        "proximity:\n  camera: {horizontal_fov_deg: 1.1}\n",
        "c.yaml:2: proximity.camera.horizontal_fov_deg: a standard adult at 1.00 m does not fit in the image",
        id="fov-1.1",
    ),
    pytest.param(
        "proximity:\n  camera: {horizontal_fov_deg: null, focal_length_px: 100000}\n",
        "c.yaml:2: proximity.camera.focal_length_px: a standard adult at 1.00 m does not fit in the image",
        id="focal-100000",
    ),
    pytest.param(
        f"proximity:\n  body: {BODY_AT_MAXIMUM}\n",
        "c.yaml:2: proximity.body: a standard adult at 1.00 m is read as 3.22 m (at most 10% off)",
        id="body-priors-at-maximum",
    ),
    pytest.param(
        "perception:\n  pose: {min_detection_confidence: 1.0}\n",
        "c.yaml:2: perception.pose.min_detection_confidence: 1: every person the pose model scores "
        "below 1 is dropped (at 1: everyone), so they are never in the protective zone; at most 0.8",
        id="pose-detection-1.0",
    ),
    pytest.param(
        "perception:\n  pose: {min_presence_confidence: 1.0}\n",
        "c.yaml:2: perception.pose.min_presence_confidence: 1: every person",
        id="pose-presence-1.0",
    ),
    pytest.param(
        "perception:\n  evidence_filter: {enter_threshold: 1.0}\n",
        "c.yaml:2: perception.evidence_filter.enter_threshold: a steady open palm (classifier 0.8) "
        "is never acted on at 30 frames/s",
        id="enter-threshold-1.0",
    ),
    pytest.param(
        "perception:\n  evidence_filter: {process_std: 0.0001, min_consistent_frames: 30}\n",
        "c.yaml:2: perception.evidence_filter.process_std: a steady open palm (classifier 0.8) is "
        "never acted on",
        id="slow-filter",
    ),
    pytest.param(
        "gestures:\n  pointing: {hold_s: 0}\n",
        "c.yaml:2: gestures.pointing.hold_s: 0 s: a hand passing through the view in that shape "
        "starts the base (navigate)",
        id="pointing-hold-0",
    ),
    pytest.param(
        "gestures:\n  pointing: {min_confidence: 0}\n",
        "c.yaml:2: gestures.pointing.min_confidence: 0: any unclear hand shape starts the base",
        id="pointing-confidence-0",
    ),
    pytest.param(
        "perception:\n  pose: {num_poses: 1}\n",
        "c.yaml:2: perception.pose.num_poses: 1: only the operator is seen",
        id="one-pose",
    ),
    pytest.param(
        "proximity:\n  auto_clear_after_s: 0\n  lost_in_zone_timeout_s: 0\n",
        "c.yaml:2: proximity.auto_clear_after_s: 0 s: a proximity stop clears after the zone looked "
        "empty for only 0 s",
        id="auto-clear-0",
    ),
    pytest.param(
        "proximity:\n  auto_clear_after_s: 0\n  lost_in_zone_timeout_s: 0\n",
        "c.yaml:3: proximity.lost_in_zone_timeout_s: 0 s: a person lost from view inside the "
        "protective zone counts as gone after 0 s",
        id="lost-in-zone-0",
    ),
    pytest.param(
        "can:\n  estop_repeat_period_s: 2\n",
        "c.yaml:2: can.estop_repeat_period_s: 2 s: a drive that missed the EStop frame hears it again "
        "only 2 s later and runs on (1.00 m at 0.5 m/s); at most 0.2 s",
        id="estop-repeat-2s",
    ),
    pytest.param(
        "perception:\n  camera_timeout_s: 30\n",
        "c.yaml:2: perception.camera_timeout_s: 30 s is too long for a watchdog (a camera that "
        "stopped delivering is found this late: 15.0 m at 0.5 m/s; at most 1 s",
        id="camera-timeout-30",
    ),
]


def _errors(tmp_path: Path, text: str) -> list[str]:
    path = tmp_path / "c.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_checked_config(path)
    return [e.replace(str(path), "c.yaml") for e in info.value.errors]


@pytest.mark.parametrize(("text", "expected"), ISSUE_ROWS)
def test_every_row_of_the_issue_is_refused_with_its_consequence(
    tmp_path: Path, text: str, expected: str
) -> None:
    errors = _errors(tmp_path, text)
    assert any(e.startswith(expected) for e in errors), errors


def test_check_config_run_and_reload_refuse_the_same_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "c.yaml"
    path.write_text("can:\n  estop_repeat_period_s: 2\n", encoding="utf-8")
    expected = f"{path}:2: can.estop_repeat_period_s: 2 s: a drive that missed the EStop frame"

    assert main(["check-config", str(path)]) == 2
    assert expected in capsys.readouterr().err
    with pytest.raises(ConfigError) as reload_refused:  # what a reload loads with
        load_config_here(path)
    assert any(e.startswith(expected) for e in reload_refused.value.errors)
    run = subprocess.run(  # the daemon itself: exit 2 at once, not started latched
        [
            sys.executable,
            "-m",
            "supervisor",
            "run",
            "--config",
            str(path),
            "--simulated-drives",
            "--source",
            f"scenario:{default_config_path().parent / 'scenarios' / 'demo.yaml'}",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert run.returncode == 2, run.stderr[-2000:]
    assert expected in run.stderr


def test_the_shipped_default_is_inside_the_envelope_with_every_margin_shown() -> None:
    cfg = load_checked_config(default_config_path())
    envelope = envelope_of(cfg)
    assert envelope.problems() == []
    bounds = [b for h in envelope.hazards for b in h.bounds]
    assert bounds and all(b.ok for b in bounds)
    table = envelope.table()
    for hazard in (
        "estop_gesture",
        "quick_stop",
        "controlled_stop",
        "supervisor_death",
        "stale_evidence",
        "separation",
        "person_detection",
        "unintended_start",
    ):
        assert any(line.startswith(f"  {hazard}: ") for line in table), table
    assert sum(": margin " in line and line.endswith(", ok") for line in table) == len(bounds)


def test_check_config_show_prints_the_envelope(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check-config", str(default_config_path()), "--show"]) == 0
    out = capsys.readouterr().out
    assert "safety envelope (worst case at 0.5 m/s" in out
    assert (
        "  supervisor_death: supervisor dies -> standstill (drive's own dead-man) -> 0.583 s, 0.21 m" in out
    )
    assert "bound: left dead-man <= 1000 ms" in out and "margin 750 ms, ok" in out


def test_the_e_stop_gesture_time_is_the_real_filter_at_the_frame_rate() -> None:
    cfg = SupervisorConfig()
    at_30 = time_to_act(Gesture.OPEN_PALM, cfg.gestures, cfg.perception.evidence_filter, 30.0)
    at_15 = time_to_act(Gesture.OPEN_PALM, cfg.gestures, cfg.perception.evidence_filter, 15.0)
    assert at_30 is not None and at_15 is not None
    # whole frames: the fourth frame at 30 frames/s (the filter needs 2 consistent frames and a
    # probability of 0.6; the hold tracker the palm's 0.6 confidence)
    assert at_30 == pytest.approx(3 / 30.0)
    assert at_15 >= at_30
    unreachable = cfg.perception.evidence_filter.model_copy(update={"enter_threshold": 1.0})
    assert time_to_act(Gesture.OPEN_PALM, cfg.gestures, unreachable, 30.0) is None


def _adi(cfg: SupervisorConfig) -> SupervisorConfig:
    eds = device_eds(ADI_FIRMWARE_EDS)
    if isinstance(eds, str):
        pytest.skip(eds)
    drive = cfg.can.left_drive.model_copy(
        update={"eds": eds, "consumer_heartbeat_ms": 0, "external_stop_chain": True}
    )
    return cfg.model_copy(
        update={"can": cfg.can.model_copy(update={"left_drive": drive, "right_drive": drive})}
    )


def test_the_adi_drive_is_modelled_from_its_eds() -> None:
    cfg = _adi(SupervisorConfig())
    (left, right) = drive_models(cfg)
    # no 0x6085: the master writes the quick stop deceleration into 0x6084, which it quick-stops with
    assert "0x6084" in left.quick_stop_source and "no 0x6085" in left.quick_stop_source
    assert left.quick_stop_mps2 == pytest.approx(1.5, rel=1e-6)
    assert left.dead_man_s is None and left.external_stop_chain  # no 0x1016: no dead-man of its own
    envelope = compute_envelope(cfg, (left, right))
    assert envelope.problems() == []
    death = envelope.hazard("supervisor_death")
    assert all("no dead-man, external stop chain declared" in t.name for t in death.chain)


def test_a_drive_that_brakes_softer_than_the_protective_distance_assumes_is_refused() -> None:
    cfg = SupervisorConfig()
    soft = DriveModel(
        "left", 1, "consumer_heartbeat_ms", 0.25, False, 0.48, "0x6084 = 0.48 m/s² (as measured)", 0.48
    )
    ((loc, message),) = compute_envelope(cfg, (soft,)).problems()
    assert loc == ("proximity", "separation", "robot_deceleration_mps2")
    assert message.startswith("1 m/s² is more than the left drive (node 1) brakes in a quick stop: 0.48 m/s²")
    # with the real braking the distance where full speed is allowed grows (3.44 m -> 3.52 m)
    assert "is 3.52 m, not 3.44 m: set it to at most 0.48" in message
    fixed = cfg.proximity.model_copy(
        update={"separation": cfg.proximity.separation.model_copy(update={"robot_deceleration_mps2": 0.48})}
    )
    assert compute_envelope(cfg.model_copy(update={"proximity": fixed}), (soft,)).problems() == []


def test_the_measured_latency_replaces_a_smaller_configured_one() -> None:
    cfg = SupervisorConfig()
    configured = envelope_of(cfg).hazard("estop_gesture")
    measured = envelope_of(cfg, measured_latency_s=0.5).hazard("estop_gesture")
    assert measured.time_s == pytest.approx(configured.time_s + 0.30)  # 0.5 s measured, 0.2 s configured
    assert math.isclose(
        envelope_of(cfg, measured_latency_s=0.1).hazard("estop_gesture").time_s, configured.time_s
    )


def test_an_acknowledged_long_watchdog_is_shown_acknowledged(tmp_path: Path) -> None:
    path = tmp_path / "rig.yaml"
    path.write_text(
        "can:\n  left_drive: {consumer_heartbeat_ms: 4000}\n  right_drive: {consumer_heartbeat_ms: 4000}\n"
        "acknowledge:\n  long_watchdogs: the vcan VM runs 15x slower than a robot\n"
    )
    cfg = load_checked_config(path)
    table = "\n".join(envelope_of(cfg).table())
    assert "left dead-man <= 1000 ms" in table and "ACKNOWLEDGED" in table
    assert load_config(path).acknowledge.long_watchdogs


def test_a_quick_stop_written_as_zero_counts_never_stops_and_is_refused(tmp_path: Path) -> None:
    # 1e-320 m/s² passes "greater than 0" and is written to 0x6085 as 0 counts/s²: the envelope
    # must say the drive never stops, not divide by zero (found by the config fuzz)
    errors = _errors(tmp_path, "can:\n  limits:\n    quick_stop_deceleration_mps2: 1.0e-320\n")
    assert any("quick_stop_deceleration_mps2" in e or "robot_deceleration_mps2" in e for e in errors), errors
    assert any("never" in e or "inf" in e for e in errors), errors
