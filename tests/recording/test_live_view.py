"""The live view's access rules with a real WebSocket client (``websockets``) against the real
Foxglove SDK server: off and on loopback by default, a non-loopback address refused without a
token, and with a token a client without it is turned away (401) while one with it is served."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator

import pytest
from pydantic import ValidationError
from websockets.exceptions import InvalidStatus

from recording.ws_client import FoxgloveClient
from supervisor.config.live_view import LiveViewConfig
from supervisor.recording import topics
from supervisor.recording.live_view import LiveView
from supervisor.recording.messages import Item

TOKEN = "a-secret-of-more-than-16-chars"


def test_the_live_view_is_off_and_on_loopback_by_default() -> None:
    cfg = LiveViewConfig()
    assert cfg.enabled is False and cfg.address == "127.0.0.1" and cfg.token is None
    with pytest.raises(ValidationError, match="not loopback; set a token"):
        LiveViewConfig(enabled=True, address="0.0.0.0")
    assert LiveViewConfig(enabled=True, address="0.0.0.0", token=TOKEN).token == TOKEN


@pytest.fixture
def gated_view() -> Iterator[LiveView]:
    view = LiveView(LiveViewConfig(enabled=True, port=0, token=TOKEN)).start()
    stop = threading.Event()

    def tick() -> None:  # what the loop's capture does: a state message per tick
        n = 0
        while not stop.wait(0.02):
            n += 1
            view.offer([Item(n * 0.02, time.time_ns(), topics.STATE, {"tick": n, "state": "idle"})])

    ticker = threading.Thread(target=tick, daemon=True)
    ticker.start()
    yield view
    stop.set()
    ticker.join(2.0)
    view.close()


def test_a_token_gate_refuses_a_client_without_it_and_serves_one_with_it(gated_view: LiveView) -> None:
    assert gated_view.port is not None
    for path in ("/", "/?token=wrong-token-of-enough-length"):
        with pytest.raises(InvalidStatus) as refused:
            FoxgloveClient("127.0.0.1", gated_view.port, path)
        assert refused.value.response.status_code == 401
    with FoxgloveClient("127.0.0.1", gated_view.port, f"/?token={TOKEN}") as client:
        assert client.subprotocol is not None and client.subprotocol.startswith("foxglove.")
        channels = client.channels_until({topics.STATE}, 10.0)
        assert channels[topics.STATE]["schemaName"] == "gesture_supervisor.State"
        got = client.messages(client.subscribe([channels[topics.STATE]]), {topics.STATE}, 10.0)
    assert json.loads(got[topics.STATE][-1])["state"] == "idle"
    assert gated_view._gate is not None and gated_view._gate.refused == 2
