"""The live view: the recorder's channels over the Foxglove WebSocket protocol (``foxglove-sdk``).

Off by default (``live_view.enabled``), on loopback by default. A client (Foxglove: "Open
connection", ``ws://127.0.0.1:8765``) subscribes to any of the topics of
:mod:`supervisor.recording.topics`. Messages come from :class:`~supervisor.recording.capture.Capture`
through :meth:`LiveView.offer` into a bounded queue (overflow counted, the oldest kept first
dropped); a sender thread logs them on the SDK's channels, and the SDK's server sends them to
each client with its own bounded backlog. The tick never waits for a client.

With ``live_view.token`` the SDK's server listens on a free loopback port and a small gate
(:class:`TokenGate`) listens on the configured address: it reads the WebSocket upgrade request
(bounded in size and time), lets it through only when its query carries ``token=<the token>``
(compared in constant time), and then relays bytes both ways. Without a token only loopback is
allowed (the config refuses anything else), as for the metrics.
"""

from __future__ import annotations

import hmac
import logging
import select
import socket
import threading
from collections import deque
from collections.abc import Sequence
from typing import TYPE_CHECKING
from urllib.parse import parse_qs, urlsplit

from supervisor.recording.messages import Item

if TYPE_CHECKING:
    from supervisor.config.live_view import LiveViewConfig

log = logging.getLogger(__name__)
QUEUE_SIZE = 2000  # messages waiting for the sender thread
MAX_REQUEST_BYTES = 8192
REQUEST_DEADLINE_S = 5.0
MAX_GATED_CONNECTIONS = 8


class LiveView:
    """The Foxglove WebSocket server and its sender thread (see the module docstring)."""

    def __init__(self, cfg: LiveViewConfig) -> None:
        self.cfg = cfg
        self._queue: deque[Item] = deque()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._send_loop, name="live-view", daemon=True)
        self._server: object | None = None
        self._gate: TokenGate | None = None
        self.port: int | None = None
        self.counters = {"sent": 0, "dropped": 0, "errors": 0}

    def start(self) -> LiveView:
        """Start the server (set-up path).

        Raises:
            OSError: the address or port cannot be bound.
        """
        import foxglove  # noqa: PLC0415

        from supervisor.recording.channels import ChannelSet  # noqa: PLC0415
        from supervisor.recording.sdk_log import limit_sdk_log  # noqa: PLC0415

        limit_sdk_log()
        self._context = foxglove.Context()
        self._channels = ChannelSet(self._context).create_all()
        cfg = self.cfg
        gated = cfg.token is not None
        try:
            server = foxglove.start_server(
                name="gesture-supervisor", host="127.0.0.1" if gated else cfg.address,
                port=0 if gated else cfg.port, context=self._context,
            )  # fmt: skip
        except Exception as exc:  # the SDK's own error type for a port in use
            raise OSError(f"live view: cannot listen on {cfg.address}:{cfg.port}: {exc}") from exc
        self._server = server
        self.port = int(server.port)
        if gated:
            assert cfg.token is not None
            self._gate = TokenGate(cfg.address, cfg.port, ("127.0.0.1", self.port), cfg.token).start()
            self.port = self._gate.port
        self._thread.start()
        log.info("live view: ws://%s:%d (Foxglove WebSocket)%s", cfg.address, self.port,
                 ", token required" if gated else "")  # fmt: skip
        return self

    def offer(self, items: Sequence[Item]) -> None:
        """Any thread, never blocks: queue for the sender (oldest dropped when full, counted)."""
        queue = self._queue
        for item in items:
            if len(queue) >= QUEUE_SIZE:
                queue.popleft()
                self.counters["dropped"] += 1
            queue.append(item)
        self._wake.set()

    def _send_loop(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(0.5)
            self._wake.clear()
            while self._queue and not self._stop.is_set():
                item = self._queue.popleft()
                try:
                    self._channels.log(item)
                    self.counters["sent"] += 1
                except Exception:  # a message the SDK refuses is lost, never the daemon
                    self.counters["errors"] += 1
                    if self.counters["errors"] == 1:
                        log.exception("live view: a message could not be sent")

    def stats(self) -> dict[str, object]:
        return {"url": f"ws://{self.cfg.address}:{self.port}", "token": self.cfg.token is not None,
                **self.counters}  # fmt: skip

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        if self._gate is not None:
            self._gate.close()
        server = self._server
        if server is not None:
            server.stop()  # type: ignore[attr-defined]
            self._server = None


def token_allowed(request_head: bytes, token: str) -> bool:
    """Whether an HTTP upgrade request's target carries ``token=<token>`` (constant time)."""
    try:
        line = request_head.split(b"\r\n", 1)[0].decode("latin-1")
        target = line.split(" ")[1]
    except (IndexError, UnicodeDecodeError):
        return False
    given = parse_qs(urlsplit(target).query).get("token", [""])[0]
    return hmac.compare_digest(given.encode(), token.encode())


class TokenGate:
    """Listens on the public address; relays to the loopback server only with the token."""

    def __init__(self, address: str, port: int, upstream: tuple[str, int], token: str) -> None:
        family = socket.AF_INET6 if ":" in address else socket.AF_INET
        self._listener = socket.socket(family, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind((address, port))
        self._listener.listen(16)
        self.port = int(self._listener.getsockname()[1])
        self._upstream = upstream
        self._token = token
        self._slots = threading.BoundedSemaphore(MAX_GATED_CONNECTIONS)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._accept_loop, name="live-view-gate", daemon=True)
        self.refused = 0

    def start(self) -> TokenGate:
        self._thread.start()
        return self

    def _accept_loop(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._listener], [], [], 0.5)
            if not ready:
                continue
            try:
                conn, _peer = self._listener.accept()
            except OSError:
                continue
            if not self._slots.acquire(blocking=False):
                conn.close()  # at most MAX_GATED_CONNECTIONS viewers at once
                continue
            threading.Thread(target=self._serve, args=(conn,), name="live-view-relay", daemon=True).start()

    def _serve(self, conn: socket.socket) -> None:
        try:
            head = self._read_head(conn)
            if head is None or not token_allowed(head, self._token):
                self.refused += 1
                conn.sendall(b"HTTP/1.1 401 Unauthorized\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")
                return
            with socket.create_connection(self._upstream, timeout=5.0) as upstream:
                upstream.sendall(head)
                self._relay(conn, upstream)
        except OSError:
            pass
        finally:
            conn.close()
            self._slots.release()

    @staticmethod
    def _read_head(conn: socket.socket) -> bytes | None:
        conn.settimeout(REQUEST_DEADLINE_S)
        data = b""
        while b"\r\n\r\n" not in data:
            if len(data) > MAX_REQUEST_BYTES:
                return None
            chunk = conn.recv(4096)
            if not chunk:
                return None
            data += chunk
        return data

    def _relay(self, a: socket.socket, b: socket.socket) -> None:
        a.settimeout(None)
        b.settimeout(None)
        pair = {a: b, b: a}
        while not self._stop.is_set():
            ready, _, _ = select.select(list(pair), [], [], 0.5)
            for sock in ready:
                chunk = sock.recv(65536)
                if not chunk:
                    return
                pair[sock].sendall(chunk)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._listener.close()
