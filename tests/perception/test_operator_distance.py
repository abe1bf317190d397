"""An operator pointing at 2 m drives the base slowly; at 0.8 m the base does not move (issue 21).

Real MediaPipe on a real photograph (a woman pointing up at a webcam, about 0.8 m away, from the
second development set), run through ``replay``: perception, ranging, speed and separation
monitoring and the core, as a subprocess. The 2 m operator is the same photograph shrunk to 0.4
of its size inside a grey frame of the same size: what the camera would see of her (and of
everything behind her) 2.5 times as far away. No other change, so the two runs differ only in
the distance the estimator reads.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from perception.helpers import run_cli, write_video

PHOTO = "gestures/pointing/mari__D__0.jpg"  # data-extra: Mariia00/ASL, webcam 640x480
FRAMES, FPS = 40, 10.0  # 4 s: the 1 s hold, then driving


def operator_at(photo: Path, scale: float) -> np.ndarray:
    image = cv2.imread(str(photo))
    assert image is not None, photo
    h, w = image.shape[:2]
    frame = np.full_like(image, 128)
    sw, sh = round(w * scale), round(h * scale)
    y0, x0 = (h - sh) // 2, (w - sw) // 2
    frame[y0 : y0 + sh, x0 : x0 + sw] = cv2.resize(image, (sw, sh), interpolation=cv2.INTER_AREA)
    return frame


def replay(frame: np.ndarray, tmp_path: Path, name: str, env: dict[str, str]) -> list[dict[str, object]]:
    video = write_video(tmp_path / f"{name}.mp4", [frame] * FRAMES, FPS)
    events = tmp_path / f"{name}.jsonl"
    proc = run_cli(["replay", str(video), "--events", str(events), "--no-progress"], env=env)
    assert proc.returncode == 0, proc.stderr
    return [json.loads(line) for line in events.read_text().splitlines()]


@pytest.mark.models
def test_an_operator_at_2_m_drives_slowly_and_at_0_8_m_the_base_does_not_move(
    model_env: dict[str, str], data_extra_dir: Path, tmp_path: Path
) -> None:
    photo = data_extra_dir / PHOTO
    near, far = operator_at(photo, 1.0), operator_at(photo, 0.4)
    cv2.imwrite(str(tmp_path / "near.png"), near)
    cv2.imwrite(str(tmp_path / "far.png"), far)
    proc = run_cli(["detect", "--json", str(tmp_path / "near.png"), str(tmp_path / "far.png")], env=model_env)
    assert proc.returncode == 0, proc.stderr
    seen = [json.loads(line) for line in proc.stdout.splitlines()]
    distances = [min(p["distance_m"] for p in r["persons"]) for r in seen]
    assert distances[0] == pytest.approx(0.8, abs=0.15) and distances[1] == pytest.approx(2.0, abs=0.3)
    assert all(any(h["gesture"] == "pointing" for h in r["hands"]) for r in seen)

    far_events = replay(far, tmp_path, "far", model_env)
    drives = [e for e in far_events if e.get("action") == "navigate"]
    assert drives, far_events
    # slowly: below the configured 0.3 m/s of pointing N, and above standstill
    assert all(0.0 < float(e["linear"]) < 0.2 for e in drives), drives
    assert far_events[-1]["final_state"] == "executing"

    near_events = replay(near, tmp_path, "near", model_env)
    assert not [e for e in near_events if e.get("action") == "navigate"], near_events
    assert near_events[-1]["final_state"] == "estop"
    assert "person_in_protective_zone" in near_events[-1]["causes"]
