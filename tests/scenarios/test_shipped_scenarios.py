"""The shipped scenarios (config/scenarios/*.yaml) through the real core, checked event by event,
and the issue-5 walk-in scenario against the default ISO/TS 15066 zones."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from supervisor.core.zones import separation_distances
from supervisor.files.config_file import default_config_path, load_config
from supervisor.files.scenario import load_scenario
from supervisor.simulation import run_scenario

SCENARIOS = default_config_path().parent / "scenarios"
PROTECTIVE = "person_in_protective_zone"


def simulate(path: Path) -> list[dict[str, object]]:
    scenario = load_scenario(path)
    config = load_config(overrides=scenario.config, overrides_origins=scenario.config_origins)
    return list(run_scenario(scenario, config))


def transitions(records: list[dict[str, object]]) -> list[tuple[object, object, object]]:
    return [(r["from"], r["to"], r["cause"]) for r in records if r["kind"] == "transition"]


def test_demo_drives_estops_resets_and_homes() -> None:
    records = simulate(SCENARIOS / "demo.yaml")
    assert transitions(records) == [
        ("estop", "idle", "reset"),
        ("idle", "confirming", "gesture_seen"),
        ("confirming", "executing", "hold_elapsed"),
        ("executing", "estop", "estop_gesture"),
        ("estop", "idle", "reset"),
        ("idle", "confirming", "gesture_seen"),
        ("confirming", "home", "hold_elapsed"),
        ("home", "idle", "home_reached"),
    ]
    # the first reset is the operator's (boot), the second the thumbs-up gesture held 2 s
    assert [r["source"] for r in records if r["kind"] == "reset"] == ["request", "gesture"]


def test_demo_home_really_returns_to_the_start() -> None:
    summary = simulate(SCENARIOS / "demo.yaml")[-1]
    pose = summary["pose"]
    assert isinstance(pose, dict)
    tol = load_config().control.home
    assert math.hypot(pose["x"], pose["y"]) <= tol.position_tolerance_m
    assert abs(pose["theta"]) <= tol.heading_tolerance_rad


def test_demo_direction_change_within_the_gesture() -> None:
    navigate = [r for r in simulate(SCENARIOS / "demo.yaml") if r.get("action") == "navigate"]
    assert [r["direction"] for r in navigate] == ["N", "NW"]


def test_person_walks_in_slows_then_stops_and_leaving_does_not_restart() -> None:
    records = simulate(SCENARIOS / "person_walks_in.yaml")
    commands = [r for r in records if r["kind"] == "command"]
    navigate = [r for r in commands if r["action"] == "navigate"]
    scales = [r["speed_scale"] for r in navigate]
    stop_at = next(r["t"] for r in commands if r.get("cause") == "person_in_protective_zone")
    assert len(scales) >= 3 and scales == sorted(scales, reverse=True) and scales[-1] < 1.0
    assert all(float(r["t"]) < float(stop_at) for r in navigate)  # nothing moves after the stop
    assert records[-1]["final_state"] == "idle"


def test_faults_each_estop_at_their_step_and_reset_refused_while_active() -> None:
    records = simulate(SCENARIOS / "faults.yaml")
    estops = [(r["t"], r["cause"]) for r in records if r["kind"] == "transition" and r["to"] == "estop"]
    refused = [r["reason"] for r in records if r["kind"] == "reset" and not r["accepted"]]
    assert estops == [(2.0, "camera_stall"), (4.0, "drive_fault"), (6.0, "bus_error"),
                      (7.5, "perception_error"), (9.5, "stale_evidence")]
    assert refused == ["active: camera_stall"]


def walk_in(tmp_path: Path, auto_clear: str = "null") -> list[dict[str, object]]:
    """A person walks from 7 m to 0.5 m at 1 m/s while the robot navigates, then walks away."""
    steps = ["  - {t: 0.0, reset: true, person: {distance_m: 7.0}}",
             "  - {t: 0.2, hand: {gesture: pointing, direction: N}}"]
    t, d = 1.5, 7.0
    while d > 0.5:
        steps.append(f"  - {{t: {t:.2f}, person: {{distance_m: {d:.2f}}}}}")
        t, d = t + 0.1, d - 0.1
    steps.append(f"  - {{t: {t + 0.5:.2f}, person: {{distance_m: 8.0}}}}")  # gone, far away
    path = tmp_path / "walk.yaml"
    path.write_text(f"duration: {t + 8:.1f}\nconfig:\n  proximity: {{auto_clear_after_s: {auto_clear}}}\n"
                    "steps:\n" + "\n".join(steps) + "\n", encoding="utf-8")
    return simulate(path)


def test_walk_in_against_the_default_iso_zones(tmp_path: Path) -> None:
    zones = separation_distances(load_config().proximity)
    records = walk_in(tmp_path)
    navigate = [r for r in records if r["kind"] == "command" and r["action"] == "navigate"]
    stop = next(r for r in records if r["kind"] == "command" and r.get("cause") == PROTECTIVE)
    # slowed down before stopping, and the stop came once the person was within Sp
    assert min(float(r["speed_scale"]) for r in navigate) <= zones.min_speed_scale + 0.1
    walked = 7.0 - (float(stop["t"]) - 1.5)
    assert walked == pytest.approx(zones.protective_m, abs=0.15)
    assert all(float(r["t"]) < float(stop["t"]) for r in navigate)
    assert records[-1]["final_state"] == "estop"  # default clear class: needs a reset


def test_walk_in_with_auto_clear_lands_in_idle_without_motion(tmp_path: Path) -> None:
    records = walk_in(tmp_path, auto_clear="1.0")
    stop_t = next(float(r["t"]) for r in records if r.get("cause") == "person_in_protective_zone")
    later = [r for r in records if r["kind"] == "command" and float(r["t"]) > stop_t]
    assert (records[-1]["final_state"], [r["action"] for r in later]) == ("idle", ["stop"])


def test_hold_to_run_bridges_dropouts_stops_on_loss_and_max_duration() -> None:
    records = simulate(SCENARIOS / "hold_to_run.yaml")
    stops = [(r["t"], r["cause"]) for r in records if r["kind"] == "transition" and r["to"] == "idle"]
    # 2.5-2.7 s dropout bridged; unsure from 4.0 s (last sure frame 3.967 s) + 0.3 s; max duration
    assert stops == [(0.0, "reset"), (4.267, "hand_lost"), (9.5, "max_duration")]
    assert records[-1]["final_state"] == "executing"  # released and shown again at the end
