"""The distance model on real photographs and a real video, through the real pose model.

Runs ``scripts/evaluate_proximity.py --json`` once as a subprocess (the same numbers the script
prints) and checks them against the acceptance targets.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]

pytestmark = [pytest.mark.models, pytest.mark.data, pytest.mark.slow]


@pytest.fixture(scope="module")
def report(pose_model_path: Path, data_dir: Path) -> dict[str, Any]:
    env = dict(os.environ, GLOG_minloglevel="2")
    done = subprocess.run(
        [sys.executable, str(REPO / "scripts/evaluate_proximity.py"), "--json",
         "--data", str(data_dir), "--model", str(pose_model_path)],
        capture_output=True, text=True, timeout=600, env=env, check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_photos_order_near_medium_far(report: dict[str, Any]) -> None:
    assert report["pairs_total"] == 119  # 5 near, 4 medium, 11 far
    assert report["ordering"] >= 0.90, report["photos"]


def test_photos_are_almost_all_ranged(report: dict[str, Any]) -> None:
    # An undetected photo would leave its pairs out of `ordering`: keep that loophole small
    # (one far photo, COCO 192 with tiny baseball players, is missed by the lite model).
    assert report["photos_ranged"] >= 19


def test_walking_man_comes_closer(report: dict[str, Any]) -> None:
    walking = report["walking"]
    assert walking["frames"] == 144
    assert walking["frames_with_operator"] >= 140
    assert walking["spearman_rho"] <= -0.8
    # the tracker bridges missed detections (every third frame and a 10-frame gap removed)
    assert walking["spearman_rho_with_dropouts"] <= -0.8
    # "roughly 20 % closer over the clip"
    ratio = walking["last_distance_m"] / walking["first_distance_m"]
    assert 0.65 <= ratio <= 0.9
