"""The real daemon's incident recorder and live view: ``record`` over the socket writes an MCAP
file, and a Foxglove WebSocket client receives the live channels."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from harness import Daemon, wait_for
from recording.ws_client import FoxgloveClient  # tests/recording (tests/ is on the path)

from supervisor.daemon.control_socket import request
from supervisor.recording import topics
from supervisor.recording.store import recordings, summarize


@pytest.fixture
def daemons() -> Iterator[list[Daemon]]:
    started: list[Daemon] = []
    yield started
    for daemon in started:
        daemon.stop()


def _live_port(daemon: Daemon) -> int:
    status = daemon.wait_status(lambda s: s["recording"]["live_view"]["url"], "the live view's address")
    return int(status["recording"]["live_view"]["url"].rsplit(":", 1)[1])


def _receive(port: int, wanted: set[str], timeout_s: float = 30.0) -> dict[str, list[bytes]]:
    client = FoxgloveClient("127.0.0.1", port)
    try:
        channels = client.channels_until(wanted, timeout_s)
        assert wanted <= set(channels), f"advertised: {sorted(channels)}"
        subscriptions = client.subscribe([channels[topic] for topic in sorted(wanted)])
        return client.messages(subscriptions, wanted, timeout_s)
    finally:
        client.close()


def test_record_over_the_socket_and_the_live_view(daemons: list[Daemon], tmp_path: Path) -> None:
    daemon = Daemon(tmp_path / "d", live_view={"enabled": True, "port": 0})
    daemons.append(daemon)
    daemon.start()
    got = _receive(_live_port(daemon), {topics.STATE, topics.CAN, topics.EVIDENCE})
    state = json.loads(got[topics.STATE][-1])
    assert state["state"] == "estop" and "startup" in state["causes"]
    assert json.loads(got[topics.CAN][0])["direction"] in ("rx", "tx")

    reply = request(daemon.socket, {"cmd": "record"}, timeout_s=5.0)
    assert reply["ok"], reply

    def requested() -> Path | None:
        return next((p for p in recordings(daemon.incidents_dir) if "-request-" in p.name), None)

    path = wait_for(requested, 30.0, "the requested recording")
    summary = summarize(path)
    assert summary.incident["trigger"] == "request" and summary.channels[topics.STATE] > 10
    status = daemon.status()
    assert status["recording"]["recorder"]["recordings"] >= 1
