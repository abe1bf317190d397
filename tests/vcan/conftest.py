"""Fixtures for the vcan suite: real SocketCAN on ``vcan0``, separate processes, a bus recorder.

Every test here needs a usable SocketCAN interface (``GESTURE_SUPERVISOR_TEST_CAN``, default
``socketcan:vcan0``). Where the kernel has no CAN, the tests skip with the reason; run them with
``hil/run-vcan-tests``, which boots a small VM with a CAN-capable kernel when needed.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import can
import pytest
from vcan_support import ENV, CanTarget, Recorder, Rig, probe


@pytest.fixture(scope="session")
def vcan() -> CanTarget:
    """The usable SocketCAN target, or skip with the reason."""
    found = probe(os.environ.get(ENV, "socketcan:vcan0"))
    if isinstance(found, str):
        pytest.skip(found)
    return found


@pytest.fixture(autouse=True)
def _require_vcan(request: pytest.FixtureRequest) -> None:
    """Every test marked ``vcan`` needs the interface; the skip reason says how to get it.

    Unmarked tests here (the runner's own unit tests) run on any host with the main suite.
    """
    if request.node.get_closest_marker("vcan") is not None:
        request.getfixturevalue("vcan")


@pytest.fixture
def bus(vcan: CanTarget) -> Iterator[can.BusABC]:
    """A bus on the channel, closed after the test."""
    with vcan.bus() as b:
        yield b


@pytest.fixture
def rig(vcan: CanTarget, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Rig]:
    """A bus recorder and the rig's processes (daemon, drive simulators), stopped after the test."""
    recorder = Recorder(vcan)
    rig = Rig(vcan, recorder, tmp_path_factory.mktemp("rig"))
    try:
        yield rig
    finally:
        rig.stop_all()
        recorder.close()
        print(rig.report())  # shown by pytest when the test failed
