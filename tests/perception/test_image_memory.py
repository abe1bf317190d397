"""The image bound keeps the daemon inside the unit's MemoryMax=1G (issue 24, #7).

Three 36 MP PNGs of 105 KB each once took ``run --source images:`` to a peak of 1.76 GB RSS.
The bound is now derived from the memory the daemon may use (the arithmetic is at
``MAX_IMAGE_PIXELS`` in ``perception/frames.py``); here the real daemon and ``detect`` read
images of exactly the bound, with both models, and their measured peak RSS stays under it.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from supervisor.perception.frames import MAX_IMAGE_PIXELS

pytestmark = [pytest.mark.models, pytest.mark.slow]
MEMORY_MAX_MIB = 1024  # config/gesture-supervisor.service: MemoryMax=1G
# ru_maxrss of the one child the wrapper runs: that child's peak resident set, in KiB on Linux
_PEAK = ("import resource, subprocess, sys; done = subprocess.run(sys.argv[1:], capture_output=True); "
         "print(done.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")


def _peak_mib(args: list[str], env: dict[str, str]) -> tuple[int, float]:
    out = subprocess.run([sys.executable, "-c", _PEAK, sys.executable, "-m", "supervisor", *args],
                         capture_output=True, text=True, timeout=600, check=True, env={**os.environ, **env})
    code, kib = out.stdout.split()
    return int(code), int(kib) / 1024


@pytest.fixture
def photos(tmp_path: Path) -> Path:
    width, height = 2592, 1944
    assert width * height == MAX_IMAGE_PIXELS  # exactly the bound: the largest image that is read
    image = np.zeros((height, width, 3), np.uint8)
    image[:, :, 1] = (np.arange(width) % 256)[None, :]  # small file, full-size decode
    folder = tmp_path / "photos"
    folder.mkdir()
    for i in range(3):
        assert cv2.imwrite(str(folder / f"{i}.png"), image)
    return folder


def test_run_and_detect_on_images_at_the_bound_stay_under_memory_max(
    photos: Path, hand_model_path: Path, pose_model_path: Path
) -> None:
    env = {"GESTURE_SUPERVISOR_HAND_MODEL": str(hand_model_path),
           "GESTURE_SUPERVISOR_POSE_MODEL": str(pose_model_path)}
    run = ["run", "--source", f"images:{photos}", "--simulated-drives", "--no-services"]
    code, run_peak = _peak_mib(run, env)
    assert code == 0
    code, detect_peak = _peak_mib(["detect", str(photos / "0.png"), "--json"], env)
    assert code == 0
    print(f"peak RSS at {MAX_IMAGE_PIXELS / 1e6:.1f} MP: run {run_peak:.0f}, detect {detect_peak:.0f} MiB")
    assert run_peak < MEMORY_MAX_MIB - 100 and detect_peak < MEMORY_MAX_MIB - 100
