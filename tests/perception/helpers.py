"""Helpers of the perception tests: real images and short videos made from them.

Videos are generated into ``tmp_path`` with ``cv2.VideoWriter`` from the development set's real
photographs (never committed); a test that needs one skips with the fixtures' reason when the
data or a model is not configured.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


def manifest_rows(data_dir: Path) -> list[dict[str, str]]:
    with (data_dir / "MANIFEST.csv").open(newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def first_image(data_dir: Path, label: str, source_prefix: str = "gestures/") -> Path:
    """A development image of ``label`` in which MediaPipe found a hand (per the manifest)."""
    for row in manifest_rows(data_dir):
        wanted = row["label"] == label and row["file"].startswith(source_prefix)
        # linto: 640x480 webcam frames, quick and well lit.
        if wanted and row["hand_detected"] == "yes" and "linto" in row["file"]:
            return data_dir / row["file"]
    pytest.skip(f"no detected {label} image in the development set")


def no_hand_image(data_dir: Path) -> Path:
    for row in manifest_rows(data_dir):
        if row["label"] == "negative" and row["hand_detected"] == "no":
            return data_dir / row["file"]
    pytest.skip("no image without a hand in the development set")


def write_video(path: Path, frames: Sequence[np.ndarray], fps: float = 30.0) -> Path:
    """Write BGR frames (all the same size) as an mp4 with OpenCV."""
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, (w, h))
    assert writer.isOpened(), f"cannot write {path}"
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


def run_cli(
    args: Sequence[str], env: dict[str, str] | None = None, timeout: float = 120.0
) -> subprocess.CompletedProcess[str]:
    """The real console entry point in a subprocess."""
    return subprocess.run(
        [sys.executable, "-m", "supervisor", *args],
        capture_output=True, text=True, env=env, cwd=REPO, timeout=timeout, check=False,
    )


def assert_clean_failure(proc: subprocess.CompletedProcess[str], code: int, *needles: str) -> None:
    """Exit ``code``, a message containing every needle on stderr, and no traceback anywhere."""
    assert proc.returncode == code, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout, proc.stderr
    for needle in needles:
        assert needle in proc.stderr, (needle, proc.stderr)
