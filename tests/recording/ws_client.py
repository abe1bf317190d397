"""A Foxglove WebSocket protocol client for tests, on the ``websockets`` library's client: it
connects as Foxglove does (subprotocol ``foxglove.sdk.v1``, or the older
``foxglove.websocket.v1``), reads the server's channel advertisements, subscribes and collects
message data (binary opcode 1: subscription id, timestamp, payload)."""

from __future__ import annotations

import contextlib
import json
import struct
import time
from typing import Any

from websockets.sync.client import ClientConnection, connect
from websockets.typing import Subprotocol

SUBPROTOCOLS = [Subprotocol("foxglove.sdk.v1"), Subprotocol("foxglove.websocket.v1")]
OP_MESSAGE_DATA = 0x01


class FoxgloveClient:
    """One connection; raises ``websockets.exceptions.InvalidStatus`` when the server refuses it."""

    def __init__(self, host: str, port: int, path: str = "/", timeout_s: float = 10.0) -> None:
        self._stack = contextlib.ExitStack()
        self.conn: ClientConnection = self._stack.enter_context(connect(
            f"ws://{host}:{port}{path}", subprotocols=SUBPROTOCOLS, open_timeout=timeout_s,
            max_size=None, compression=None,
        ))  # fmt: skip
        self.subprotocol = self.conn.subprotocol

    def _next(self, deadline: float) -> str | bytes | None:
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        try:
            return self.conn.recv(timeout=left)
        except TimeoutError:
            return None

    def channels_until(self, topics: set[str], timeout_s: float) -> dict[str, dict[str, Any]]:
        """Read advertisements until every topic in ``topics`` has been advertised."""
        found: dict[str, dict[str, Any]] = {}
        deadline = time.monotonic() + timeout_s
        while not topics <= set(found):
            message = self._next(deadline)
            if message is None:
                break
            if isinstance(message, str):
                parsed = json.loads(message)
                if parsed.get("op") == "advertise":
                    for channel in parsed["channels"]:
                        found[channel["topic"]] = channel
        return found

    def subscribe(self, channels: list[dict[str, Any]]) -> dict[int, str]:
        subs = [{"id": i + 1, "channelId": ch["id"]} for i, ch in enumerate(channels)]
        self.conn.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        return {i + 1: ch["topic"] for i, ch in enumerate(channels)}

    def messages(self, subscriptions: dict[int, str], wanted: set[str], timeout_s: float
                 ) -> dict[str, list[bytes]]:  # fmt: skip
        """Receive message data until every topic in ``wanted`` has sent at least one."""
        got: dict[str, list[bytes]] = {}
        deadline = time.monotonic() + timeout_s
        while not wanted <= set(got):
            message = self._next(deadline)
            if message is None:
                break
            if isinstance(message, bytes) and message and message[0] == OP_MESSAGE_DATA:
                sub_id, _ts = struct.unpack("<IQ", message[1:13])
                got.setdefault(subscriptions[sub_id], []).append(message[13:])
        return got

    def close(self) -> None:
        self._stack.close()

    def __enter__(self) -> FoxgloveClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
