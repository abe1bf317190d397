"""Help that teaches: every command's ``--help`` has examples and exit codes; ``journal`` lists
its record kinds, refuses an unknown one and ends quietly in a pipe; ``models list`` shows the
file in force."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from supervisor.cli import COMMANDS, main
from supervisor.files.journal import RECORD_KINDS

REPO = Path(__file__).resolve().parents[2]


def _help(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--help"])
    assert exit_info.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize(
    "argv", [[name] for name in COMMANDS] + [["models", action] for action in ("list", "verify", "fetch")]
)
def test_every_commands_help_has_an_example_and_its_exit_codes(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    text = _help(argv, capsys)
    examples = text.split("examples:\n", 1)[1].split("\n\n", 1)[0]
    assert f"gesture-supervisor {' '.join(argv)}" in examples
    codes = text.split("exit codes:\n", 1)[1]
    assert "  0  " in codes


def test_journal_help_lists_every_record_kind(capsys: pytest.CaptureFixture[str]) -> None:
    text = _help(["journal"], capsys)
    for kind in RECORD_KINDS:
        assert f"\n  {kind} " in text


def test_journal_with_an_unknown_kind_is_an_error(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["journal", "--dir", str(tmp_path), "--kind", "bogus"])
    assert exit_info.value.code == 2
    assert "invalid choice: 'bogus'" in capsys.readouterr().err


def test_journal_into_a_closed_pipe_ends_quietly(tmp_path: Path) -> None:
    lines = [
        json.dumps({"ts": "2026-12-12T06:42:53.443Z", "seq": i, "kind": "transition", "from": "estop",
                    "to": "idle", "cause": "reset"})
        for i in range(20000)
    ]  # fmt: skip
    (tmp_path / "journal.jsonl").write_text("\n".join(lines) + "\n")
    proc = subprocess.Popen(
        [sys.executable, "-m", "supervisor", "journal", "--dir", str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )  # fmt: skip
    assert proc.stdout is not None and proc.stderr is not None
    first = proc.stdout.readline()  # `| head -1`: read one line and go away
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(30) == 0
    assert b"transition" in first
    assert err == ""  # no "Broken pipe", no traceback


def test_models_list_shows_the_file_in_force_from_the_environment_and_the_config(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    hand, pose = tmp_path / "my_hand.task", tmp_path / "my_pose.task"
    hand.write_bytes(b"hand")
    config = tmp_path / "config.yaml"
    cache = tmp_path / "cache"
    config.write_text(f"perception:\n  models:\n    pose_model_path: {pose}\n    cache_dir: {cache}\n")
    monkeypatch.setenv("GESTURE_SUPERVISOR_HAND_MODEL", str(hand))
    monkeypatch.delenv("GESTURE_SUPERVISOR_POSE_MODEL", raising=False)
    assert main(["models", "list", "--config", str(config)]) == 0
    out = capsys.readouterr().out
    assert f"hand model in force: {hand} (from GESTURE_SUPERVISOR_HAND_MODEL)" in out
    assert f"pose model in force: {pose} (perception.models.pose_model_path, missing)" in out
