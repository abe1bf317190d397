"""Two CPU hogs beside the real daemon on a real clip: perception sheds work (the level is in
status) instead of going stale, and a refused reset names the CPU when it is short. Runs
``scripts/cpu_starved.py`` (its 60 s figures are in the closing note of issue 25); real
MediaPipe, real subprocess, simulated drives in the daemon's process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.slow


def test_two_hogs_shed_work_and_stay_out_of_stale_evidence(
    hand_model_path: Path, pose_model_path: Path, data_dir: Path
) -> None:
    models = {"GESTURE_SUPERVISOR_HAND_MODEL": str(hand_model_path),
              "GESTURE_SUPERVISOR_POSE_MODEL": str(pose_model_path), "GESTURE_SUPERVISOR_DATA": str(data_dir)}
    done = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "cpu_starved.py"), "--seconds", "20", "--settle-s", "8",
         "--json"],
        capture_output=True, text=True, timeout=240, check=False, cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO), **models},
    )  # fmt: skip
    assert done.stdout, done.stderr[-3000:]
    figures = json.loads(done.stdout.strip().splitlines()[-1])
    assert done.returncode == 0, figures["failures"]
    assert figures["polls"] >= 20 and figures["polls_without_degrade_report"] == 0
    assert figures["max_level"] >= 1, figures  # two hogs on this machine's cores: it shed something
