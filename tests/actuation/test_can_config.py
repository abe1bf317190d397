"""The ``can:`` config section: ranges and cross-field checks, with file and line in the errors."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from supervisor.config.can import CanConfig, canopen_cob_ids
from supervisor.errors import ConfigError
from supervisor.files.config_file import load_config

REPO = Path(__file__).resolve().parents[2]


def test_defaults_are_valid_and_match_default_yaml() -> None:
    assert load_config(REPO / "config" / "default.yaml").can == CanConfig()


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"left_node_id": 3, "right_node_id": 3}, "must differ"),
        ({"estop_frame_id": 0x110}, "heartbeat_frame_id 0x110 is the same id as estop_frame_id"),
        ({"heartbeat_frame_id": 0x701}, "collides with CANopen heartbeat of the left drive"),
        ({"reset_panel_frame_id": 0x182}, "collides with CANopen tpdo1 of the right drive"),
        ({"estop_frame_id": 0x080}, "collides with CANopen SYNC"),
        ({"estop_frame_id": 0x800}, "less than or equal to 2047"),
        ({"left_node_id": 0}, "greater than or equal to 1"),
        ({"drive_heartbeat_timeout_s": 0.05, "supervisor_heartbeat_period_s": 0.05}, "must be longer than"),
        ({"stop_timeout_s": 0.1, "quick_stop_confirm_timeout_s": 0.1}, "must be longer than"),
        ({"bogus": 1}, "Extra inputs are not permitted"),
    ],
)
def test_bad_values_are_refused(fields: dict[str, object], message: str) -> None:
    with pytest.raises(ValidationError, match=None) as err:
        CanConfig.model_validate(fields)
    assert message in str(err.value)


def test_supervisor_ids_clear_of_every_node_ids_cob_ids() -> None:
    cfg = CanConfig()
    for node in (cfg.left_node_id, cfg.right_node_id):
        taken = set(canopen_cob_ids(node).values())
        assert not taken & {cfg.estop_frame_id, cfg.heartbeat_frame_id, cfg.reset_panel_frame_id}


def test_error_in_a_file_names_the_file_line_and_path(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    text = (REPO / "config" / "default.yaml").read_text()
    assert "  left_node_id: 1 " in text
    path.write_text(text.replace("  left_node_id: 1 ", "  left_node_id: 300 ", 1))
    with pytest.raises(ConfigError) as err:
        load_config(path)
    line = next(i for i, s in enumerate(path.read_text().splitlines(), start=1) if "left_node_id: 300" in s)
    assert any(f"robot.yaml:{line}" in e and "can.left_node_id" in e for e in err.value.errors), (
        err.value.errors
    )
