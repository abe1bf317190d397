"""Fixtures shared by every test folder: where the real models and the labelled data are.

Nothing here fakes them: a test that needs a model or the development set is skipped, with the
reason printed, when it is not configured.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
_SHARED = REPO.parent / "shared"


def _configured_path(env: str, fallback: Path) -> Path | None:
    value = os.environ.get(env)
    if value:
        return Path(value)
    return fallback if fallback.exists() else None


def _require(path: Path | None, what: str, env: str) -> Path:
    if path is None or not path.exists():
        pytest.skip(f"{what} not available: set {env} to its path (CI uses ../shared)")
    return path


@pytest.fixture(scope="session")
def hand_model_path() -> Path:
    env = "GESTURE_SUPERVISOR_HAND_MODEL"
    return _require(_configured_path(env, _SHARED / "models/hand_landmarker.task"), "hand model", env)


@pytest.fixture(scope="session")
def pose_model_path() -> Path:
    env = "GESTURE_SUPERVISOR_POSE_MODEL"
    fallback = _SHARED / "models/pose_landmarker_lite.rebuilt.task"
    return _require(_configured_path(env, fallback), "pose model", env)


@pytest.fixture(scope="session")
def data_dir() -> Path:
    env = "GESTURE_SUPERVISOR_DATA"
    path = _require(_configured_path(env, _SHARED / "data"), "labelled data set", env)
    return _require(path if (path / "MANIFEST.csv").exists() else None, "MANIFEST.csv", env)


@pytest.fixture(scope="session")
def data_extra_dir() -> Path:
    env = "GESTURE_SUPERVISOR_DATA_EXTRA"
    path = _require(_configured_path(env, _SHARED / "data-extra"), "second labelled data set", env)
    return _require(path if (path / "MANIFEST.csv").exists() else None, "MANIFEST.csv", env)
