"""Checks that span config sections: the ISO/TS 15066 terms must match the robot as configured."""

from __future__ import annotations

from pathlib import Path

import pytest

from supervisor.errors import ConfigError
from supervisor.files.config_file import load_config


def _errors(tmp_path: Path, text: str) -> list[str]:
    path = tmp_path / "cfg.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    return caught.value.errors


def test_separation_cannot_assume_a_faster_loop_than_configured(tmp_path: Path) -> None:
    errors = _errors(tmp_path, "control:\n  rate_hz: 20\n")
    assert len(errors) == 1
    assert "proximity.separation.control_period_s" in errors[0]
    assert "0.05 s" in errors[0]


def test_separation_cannot_assume_a_slower_robot_than_configured(tmp_path: Path) -> None:
    text = "proximity:\n  separation:\n    robot_max_speed_mps: 0.2\n"
    errors = _errors(tmp_path, text)
    speed = [e for e in errors if ": proximity.separation.robot_max_speed_mps: " in e]
    assert len(speed) == 1
    assert speed[0].startswith(f"{tmp_path / 'cfg.yaml'}:3: proximity.separation.robot_max_speed_mps")
    # and every twist whose outer wheel is faster than 0.2 m/s (safety_design), none other
    assert all("drives the outer wheel" in e for e in errors if e not in speed)


def test_explicit_zones_are_checked_against_the_iso_terms_too(tmp_path: Path) -> None:
    # issue 10: explicit distances without a cross-check let a 0.01 m zone pass with 5 m/s twists
    errors = _errors(tmp_path, "control:\n  rate_hz: 20\nproximity:\n  mode: explicit\n")
    assert any("proximity.separation.control_period_s" in e for e in errors)
    assert any("proximity.protective_distance_m: 1.2 m is below the ISO/TS 15066" in e for e in errors)


def test_shipped_default_is_consistent() -> None:
    load_config()
