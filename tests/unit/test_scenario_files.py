"""Scenario files: the format, the timeline queries, bad files, and the real ``simulate`` CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from supervisor.errors import ConfigError
from supervisor.files.config_file import default_config_path
from supervisor.files.scenario import load_scenario
from supervisor.vocabulary import Direction, Fault, Gesture, Pose2D

SCENARIOS = default_config_path().parent / "scenarios"


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def scenario_errors(tmp_path: Path, text: str) -> list[str]:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    return [e.replace(str(path), "s.yaml") for e in info.value.errors]


TIMELINE = """\
rate_hz: 10
duration: 5.0
steps:
  - t: 0.0
    reset: true
  - t: 0.5
    hand: {gesture: pointing, direction: E}
  - t: 1.05
    person: {distance_m: 2.0}
  - t: 2.0
    fault: [bus_error, drive_fault]
  - t: 2.5
    fault: null
    frames: false
  - t: 3.0
    frames: true
    hand: null
"""


def test_inputs_persist_until_changed(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, TIMELINE))
    at = s.inputs_at(1.8)
    assert at.hand is not None
    assert (at.hand.gesture, at.hand.direction, at.persons[0].distance_m) == (
        Gesture.POINTING, Direction.E, 2.0)


def test_evidence_is_the_newest_frame(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, TIMELINE))
    # the person appears at 1.05 s: first seen in the frame at 1.1 s
    before, first, after = s.inputs_at(1.08), s.inputs_at(1.1), s.inputs_at(1.15)
    assert (before.persons, first.persons[0].distance_m, after.evidence_t) == ((), 2.0, pytest.approx(1.1))


def test_faults_apply_at_their_time(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, TIMELINE))
    assert (s.inputs_at(1.99).faults, s.inputs_at(2.0).faults) == (
        frozenset(), frozenset({Fault.BUS_ERROR, Fault.DRIVE_FAULT}))


def test_no_frames_freezes_the_evidence(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, TIMELINE))
    assert [s.inputs_at(t).evidence_t for t in (2.4, 2.5, 2.9, 3.0)] == pytest.approx([2.4, 2.4, 2.4, 3.0])


def test_a_reset_is_one_frame_long(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, TIMELINE))
    assert [s.inputs_at(t).reset_requested for t in (0.0, 0.05, 0.1, 0.2)] == [True, True, False, False]


def test_frame_times_cover_the_duration(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, TIMELINE))
    times = list(s.frame_times())
    assert (len(times), times[0], times[-1]) == (51, 0.0, pytest.approx(5.0))


def test_config_overrides_are_kept(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, "duration: 1\nconfig:\n  control: {max_duration_s: 5}\n"))
    line = s.config_origins[("control", "max_duration_s")][1]
    assert (s.config, line) == ({"control": {"max_duration_s": 5}}, 3)


@pytest.mark.parametrize("name", sorted(p.name for p in SCENARIOS.glob("*.yaml")))
def test_shipped_scenarios_load(name: str) -> None:
    assert load_scenario(SCENARIOS / name).duration > 0


BAD = [
    pytest.param("rate_hz: 30\n", "s.yaml:1: duration: required key is missing", id="no-duration"),
    pytest.param("duration: 5\nsteps:\n  - t: 1\n    hnad: null\n",
                 "s.yaml:4: steps[0].hnad: unknown key 'hnad' (expected one of: t, reset, hand, person, "
                 "persons, fault, frames)", id="unknown-step-key"),
    pytest.param("duration: 5\nsteps:\n  - t: 1\n    hand: {gesture: wave}\n",
                 "s.yaml:4: steps[0].hand.gesture: unknown gesture 'wave' (expected one of: open_palm, fist, "
                 "pointing, thumbs_up, peace, unknown)", id="unknown-gesture"),
    pytest.param("duration: 5\nsteps:\n  - t: 1\n    hand: {gesture: pointing}\n",
                 "s.yaml:4: steps[0].hand: a pointing hand needs a direction (N NE E SE S SW W NW)",
                 id="pointing-without-direction"),
    pytest.param("duration: 5\nsteps:\n  - t: 1\n    fault: camera_stal\n",
                 "s.yaml:4: steps[0].fault: unknown fault 'camera_stal' (expected one of: camera_stall, "
                 "perception_error, bus_error, drive_heartbeat_lost, drive_fault, "
                 "drive_config)", id="unknown-fault"),
    pytest.param("duration: 5\nsteps:\n  - t: 2\n  - t: 1\n",
                 "s.yaml:4: steps[1].t: 1.0 is earlier than the step before (2.0)", id="out-of-order"),
    pytest.param("duration: 5\nsteps:\n  - t: 6\n",
                 "s.yaml:3: steps[0].t: 6.0 is after the end (duration 5.0)", id="after-the-end"),
    pytest.param("duration: 5\nsteps:\n  - t: 1\n    person: {distance_m: 1}\n    persons: []\n",
                 "s.yaml:3: steps[0]: give either person or persons, not both", id="person-and-persons"),
    pytest.param("duration: -1\n", "s.yaml:1: duration: -1 is out of range (must be > 0.0)", id="negative"),
    pytest.param("duration: 5\nsteps: {t: 1}\n", "s.yaml:2: steps: expected a list, got a mapping",
                 id="steps-not-a-list"),
    pytest.param("", "s.yaml:1: the file is empty (expected a mapping)", id="empty"),
]


@pytest.mark.parametrize(("text", "expected"), BAD)
def test_bad_scenario_gives_one_located_message(tmp_path: Path, text: str, expected: str) -> None:
    assert scenario_errors(tmp_path, text) == [expected]


def test_straight_and_arc_kinematics() -> None:
    straight = Pose2D().moved(0.5 * 2.0, 0.0)
    quarter = Pose2D().moved(1.0, math.pi / 2)  # radius 2/pi, quarter circle to the left
    r = 2 / math.pi
    assert (straight.x, straight.y, quarter.x, quarter.y, quarter.theta) == pytest.approx(
        (1.0, 0.0, r, r, math.pi / 2))


# --- the real CLI -----------------------------------------------------------------------------


def simulate(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "supervisor", "simulate", *args],
                          capture_output=True, text=True, timeout=60, check=False)


def test_simulate_prints_json_lines_and_a_summary() -> None:
    run = simulate(str(SCENARIOS / "faults.yaml"))
    records = [json.loads(line) for line in run.stdout.splitlines()]
    kinds = {r["kind"] for r in records}
    assert (run.returncode, records[-1]["kind"]) == (0, "summary")
    assert {"transition", "command", "reset"} <= kinds
    assert records[-1]["transitions"] == sum(r["kind"] == "transition" for r in records)


def test_simulate_bad_scenario_exits_2_with_the_location(tmp_path: Path) -> None:
    path = write(tmp_path, "duration: 5\nsteps:\n  - t: 1\n    hand: {gesture: wave}\n")
    run = simulate(str(path))
    assert (run.returncode, run.stdout, "Traceback" in run.stderr) == (2, "", False)
    assert run.stderr.startswith(f"{path}:4: steps[0].hand.gesture: unknown gesture 'wave'")


def test_simulate_bad_override_names_the_scenario_line(tmp_path: Path) -> None:
    path = write(tmp_path, "duration: 5\nconfig:\n  gestures:\n    fist: {action: hom}\n")
    run = simulate(str(path))
    assert (run.returncode, run.stderr.splitlines()[0].split(": ")[0:2]) == (
        2, [f"{path}:4", "gestures.fist.action"])


def test_simulate_bad_config_file_exits_2(tmp_path: Path) -> None:
    config = write(tmp_path, "control: {rate_hz: 0}\n", "c.yaml")
    run = simulate(str(SCENARIOS / "demo.yaml"), "--config", str(config))
    assert (run.returncode, run.stderr.splitlines()) == (
        2, [f"{config}:1: control.rate_hz: 0 is out of range (must be >= 5.0)"])


def test_simulate_missing_scenario_exits_2() -> None:
    run = simulate("/nonexistent/scenario.yaml")
    assert (run.returncode, run.stderr.strip()) == (2, "/nonexistent/scenario.yaml: file not found")
