"""Fixtures shared by every test folder: where the real models and the labelled data are, and the
check that no test leaves a python-can virtual bus open.

Nothing here fakes the models or the data: a test that needs a model or the development set is
skipped, with the reason printed, when it is not configured.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from can.interfaces import virtual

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


@pytest.fixture(scope="session")
def data_extra_2_dir() -> Path:
    env = "GESTURE_SUPERVISOR_DATA_EXTRA_2"
    path = _require(_configured_path(env, _SHARED / "data-extra-2"), "third labelled data set", env)
    return _require(path if (path / "MANIFEST.csv").exists() else None, "MANIFEST.csv", env)


def _open_virtual_buses() -> dict[object, int]:
    return {channel: len(queues) for channel, queues in list(virtual.channels.items())}


class _Unclosed(logging.Handler):
    """python-can's warning for a bus garbage-collected without ``shutdown()``."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.buses: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        message = record.getMessage()
        if message.startswith("VirtualBus was not properly shut down"):
            self.buses.append(message)


@pytest.fixture(autouse=True)
def no_virtual_bus_left_open() -> Iterator[None]:
    """Fail a test that leaves a python-can ``virtual`` bus open (python-can's own conftest idea).

    An open ``VirtualBus`` keeps its channel and queue: the next test on that channel receives
    the frames of this one. Buses a wider-scoped fixture opened before the test are not the
    test's: only what the test added and did not ``shutdown()`` counts, whether it is still
    referenced or was collected meanwhile (python-can then warns, and shuts it down itself).
    """
    before = _open_virtual_buses()
    unclosed = _Unclosed()
    can_log = logging.getLogger("can.bus")
    can_log.addHandler(unclosed)
    try:
        yield
    finally:
        can_log.removeHandler(unclosed)
    after = _open_virtual_buses()
    left = {str(ch): n - before.get(ch, 0) for ch, n in after.items() if n > before.get(ch, 0)}
    assert not left, f"virtual CAN buses left open (channel: buses): {left}; shutdown() them"
    assert not unclosed.buses, f"{len(unclosed.buses)} virtual CAN bus(es) collected without shutdown()"
