"""Fixtures of the perception tests (helpers in ``helpers.py``)."""

from __future__ import annotations

import http.server
import os
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import cv2
import pytest

from perception.helpers import write_video


@pytest.fixture
def make_video(tmp_path: Path) -> Callable[..., Path]:
    """``make_video([(image, n), ...], fps=30)``: a video of each image repeated n times."""

    def make(parts: Sequence[tuple[Path, int]], fps: float = 30.0, name: str = "clip.mp4") -> Path:
        images = [cv2.imread(str(p)) for p, _ in parts]
        h, w = images[0].shape[:2]
        frames = [
            cv2.resize(img, (w, h)) for img, (_, n) in zip(images, parts, strict=True) for _ in range(n)
        ]
        return write_video(tmp_path / name, frames, fps)

    return make


@pytest.fixture
def model_env(hand_model_path: Path, pose_model_path: Path) -> dict[str, str]:
    """Environment for a CLI subprocess with the real models configured."""
    env = dict(os.environ)
    env["GESTURE_SUPERVISOR_HAND_MODEL"] = str(hand_model_path)
    env["GESTURE_SUPERVISOR_POSE_MODEL"] = str(pose_model_path)
    env["XDG_CACHE_HOME"] = str(Path(env.get("TMPDIR", "/tmp")) / "gs-test-empty-cache")
    return env


@pytest.fixture
def http_files(tmp_path: Path) -> Iterator[tuple[str, Path]]:
    """A real HTTP server on 127.0.0.1 serving ``tmp_path/www``; yields (base URL, folder)."""
    root = tmp_path / "www"
    root.mkdir()

    class Handler(http.server.SimpleHTTPRequestHandler):
        def __init__(self, *args: object, **kwargs: object) -> None:
            super().__init__(*args, directory=str(root), **kwargs)  # type: ignore[arg-type]

        def log_message(self, *args: object) -> None:
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}", root
    finally:
        server.shutdown()
        server.server_close()
