"""``check-config FILE --show``: the gesture map, pointing twists and zones in force, with origins;
and partial gesture bindings keeping their own gesture's defaults (what ``--show`` made visible)."""

from __future__ import annotations

from pathlib import Path

import pytest

from supervisor.cli import main
from supervisor.files.config_file import load_config
from supervisor.vocabulary import Direction, Gesture, GestureAction


def _show(path: Path, capsys: pytest.CaptureFixture[str]) -> list[str]:
    """The map in force: ``--show``'s lines before the safety envelope table (tested on its own)."""
    assert main(["check-config", str(path), "--show"]) == 0
    lines = capsys.readouterr().out.splitlines()
    return lines[: next(i for i, line in enumerate(lines) if line.startswith("safety envelope"))]


def _line(lines: list[str], start: str) -> str:
    found = [line for line in lines if line.startswith(" ") and line.strip().startswith(start)]
    assert len(found) == 1, (start, lines)
    return found[0]


def test_show_lists_every_gesture_direction_and_zone_with_where_it_comes_from(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "site.yaml"
    path.write_text(
        "gestures:\n"
        "  fist: {hold_s: 1.5}\n"
        "  pointing:\n"
        "    directions:\n"
        "      N: {linear: 0.25, angular: 0.0}\n"
        "      NE: disabled\n      E: disabled\n      SE: disabled\n      S: disabled\n"
        "      SW: disabled\n      W: disabled\n      NW: disabled\n"
        "proximity:\n"
        "  warning_margin_m: 1.0\n"
    )
    lines = _show(path, capsys)

    for gesture in Gesture:
        if gesture is not Gesture.UNKNOWN:
            assert _line(lines, gesture.value)
    assert "estop     at once" in _line(lines, "open_palm") and "[default]" in _line(lines, "open_palm")
    fist = _line(lines, "fist")
    assert "home" in fist and "hold 1.5 s" in fist and "confidence >= 0.7" in fist
    assert f"[{path}:2; default action, min_confidence]" in fist
    assert "none" in _line(lines, "peace")
    for direction in Direction:
        assert _line(lines, f"{direction.value} ")
    assert _line(lines, "N ") == f"  N  +0.25 m/s +0.00 rad/s [{path}:5]"
    assert _line(lines, "NE ") == f"  NE disabled [{path}:6]"
    # SSM: no motion inside Sp(0) = 1.6 x 0.225 + 0.85 + 0.25 + 0.02 = 1.48 m; full speed beyond
    # Sp(0.5 m/s) with the 0.5 m/s² stop ramp = 3.44 m; warning 1.0 m beyond that
    assert "protective 1.48 m = Sp(0)" in _line(lines, "protective")
    assert "full speed from 3.44 m" in _line(lines, "full speed")
    assert _line(lines, "warning ").endswith(f"warning_margin_m 1 [{path}:14]")
    assert "4.44 m" in _line(lines, "warning ")
    assert _line(lines, "separation.human_speed_mps").endswith("= 1.6 [default]")


def test_show_of_an_invalid_file_is_the_usual_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("gestures:\n  fist: {action: hom}\n")
    assert main(["check-config", str(path), "--show"]) == 2
    assert f"{path}:2: gestures.fist.action" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("gesture", "given", "action"),
    [("open_palm", "{min_confidence: 0.5}", GestureAction.ESTOP),
     ("fist", "{hold_s: 1.5}", GestureAction.HOME),
     ("thumbs_up", "{min_confidence: 0.9}", GestureAction.RESET),
     ("pointing", "{hold_s: 0.8}", GestureAction.NAVIGATE)],
)  # fmt: skip
def test_a_partial_binding_keeps_its_own_gestures_action(
    tmp_path: Path, gesture: str, given: str, action: GestureAction
) -> None:
    path = tmp_path / "partial.yaml"
    path.write_text(f"gestures:\n  {gesture}: {given}\n")
    binding = load_config(path).gestures.binding(Gesture(gesture))
    assert binding is not None and binding.action is action
