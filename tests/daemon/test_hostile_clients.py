"""Hostile local clients against the control socket and the metrics endpoint (issue 10, items 1–3).

Each attack is bounded in count and time, uses only a unix socket or loopback TCP, and ends by
checking that an operator's request still gets through.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest
from harness import wait_for

from supervisor.config.daemon import MetricsConfig, SocketConfig
from supervisor.daemon import control_socket
from supervisor.daemon.control_socket import ControlSocketServer, PeerCredentials, request
from supervisor.daemon.metrics import DaemonMetrics
from supervisor.errors import ControlSocketError


def _echo(req: dict[str, object], peer: PeerCredentials) -> dict[str, object]:
    return {"ok": True, "cmd": req.get("cmd")}


@pytest.fixture
def server(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[ControlSocketServer]:
    # these attacks come from a member of the socket group, not from the owner (root, who runs
    # the tests, has slots and a worker of its own: see the owner tests below)
    monkeypatch.setattr(control_socket, "is_owner", lambda conn: False)
    srv = ControlSocketServer(SocketConfig(mode=0o660), tmp_path / "control.sock", _echo)
    srv.start()
    yield srv
    srv.close()


def _connect(path: Path, timeout_s: float = 1.0) -> socket.socket | None:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.settimeout(timeout_s)
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            sock.connect(str(path))
            return sock
        except BlockingIOError:  # the backlog is full right now
            if time.monotonic() < deadline:
                time.sleep(0.01)
                continue
        except OSError:
            pass
        sock.close()  # the backlog stayed full: the attack already worked
        return None


def _send_line(path: Path, line: bytes, timeout_s: float = 3.0) -> bytes:
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
        sock.settimeout(timeout_s)
        sock.connect(str(path))
        sock.sendall(line)
        return sock.recv(4096)


@pytest.mark.parametrize(
    "line",
    [b"[" * 4000 + b"\n", b'{"a":' * 3000 + b"\n", b"[" * 100_000 + b"\n"],
    ids=["4000-brackets", "3000-objects", "100k-brackets-oversized"],
)
def test_a_hostile_line_gets_an_error_reply_and_the_socket_keeps_serving(
    server: ControlSocketServer, line: bytes
) -> None:
    answer = _send_line(server.path, line)

    assert b'"ok": false' in answer
    assert request(server.path, {"cmd": "status"}, timeout_s=3.0) == {"ok": True, "cmd": "status"}


def test_a_refused_peer_is_answered_at_once_without_its_request_being_read(
    server: ControlSocketServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a fake only for who the peer is (a second user needs root; test_daemon_process does that)
    monkeypatch.setattr(control_socket, "peer_allowed", lambda peer, gid: False)
    sock = _connect(server.path)
    assert sock is not None
    with sock:
        sock.settimeout(5.0)
        answer = sock.recv(4096)  # it sends nothing at all: the answer cannot depend on a request

    assert b"permission denied" in answer


def test_a_client_trickling_one_byte_at_a_time_is_cut_off_at_the_request_deadline(
    server: ControlSocketServer,
) -> None:
    sock = _connect(server.path)
    assert sock is not None
    answer = b""
    started = time.monotonic()
    with sock:
        for _ in range(12):  # at most 12 × 0.5 s
            try:
                sock.sendall(b" ")
                sock.settimeout(0.5)
                answer = sock.recv(4096)
            except TimeoutError:
                continue
            except OSError:
                break
            break
    elapsed = time.monotonic() - started

    assert b"no complete request line within 2 s" in answer
    assert elapsed < 5.5  # cut off at its 2 s deadline, not fed for as long as it trickles


def test_status_and_reset_get_through_while_50_hostile_connections_are_open(
    server: ControlSocketServer,
) -> None:
    idle = [s for s in (_connect(server.path, 0.2) for _ in range(45)) if s is not None]
    trickling = [s for s in (_connect(server.path, 0.2) for _ in range(5)) if s is not None]
    stop = threading.Event()

    def trickle() -> None:
        for _ in range(20):  # at most 2 s
            for sock in trickling:
                with contextlib.suppress(OSError):
                    sock.send(b"{")
            if stop.wait(0.1):
                return

    feeder = threading.Thread(target=trickle, daemon=True)
    feeder.start()
    try:
        started = time.monotonic()
        status = request(server.path, {"cmd": "status"}, timeout_s=5.0)
        reset = request(server.path, {"cmd": "reset"}, timeout_s=5.0)
        elapsed = time.monotonic() - started
    finally:
        stop.set()
        feeder.join(3.0)
        for sock in idle + trickling:
            sock.close()

    assert status["ok"] is True and reset == {"ok": True, "cmd": "reset"}
    assert elapsed < 5.0  # served one at a time, the idle ones alone would take 45 × 2 s


def test_more_idle_connections_than_the_bound_evict_the_oldest_not_the_operator(
    server: ControlSocketServer,
) -> None:
    bound = control_socket.LIMITS.max_pending
    idle = [s for s in (_connect(server.path, 0.2) for _ in range(bound + 20)) if s is not None]
    try:
        reply = request(server.path, {"cmd": "status"}, timeout_s=5.0)
    finally:
        for sock in idle:
            sock.close()

    assert reply["ok"] is True
    assert server.counters.evicted >= 20


# --- metrics endpoint ------------------------------------------------------------------------
@pytest.fixture
def metrics_port() -> Iterator[tuple[DaemonMetrics, int]]:
    metrics = DaemonMetrics()
    bound = metrics.serve(MetricsConfig(port=0))
    assert bound is not None
    yield metrics, bound[1]
    metrics.close()


def test_300_idle_metrics_connections_cost_no_thread_and_a_scrape_still_works(
    metrics_port: tuple[DaemonMetrics, int],
) -> None:
    metrics, port = metrics_port
    server = metrics.server
    assert server is not None
    before = threading.active_count()
    idle = []
    try:
        for _ in range(300):
            sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
            idle.append(sock)
        # every one accepted: a thread-per-connection server would have started its threads now
        wait_for(lambda: server.counters.accepted >= 300, 20, "300 connections accepted")
        threads = threading.active_count() - before
        body = urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=3).read()
    finally:
        for sock in idle:
            sock.close()

    assert threads <= 3  # at most the reply workers
    assert b"gesture_supervisor_ready" in body


def test_an_idle_metrics_connection_is_closed_after_its_request_deadline(
    metrics_port: tuple[DaemonMetrics, int],
) -> None:
    _, port = metrics_port
    with socket.create_connection(("127.0.0.1", port), timeout=8.0) as sock:
        sock.sendall(b"GET /metrics HTTP/1.1\r\n")  # never finishes its headers
        answer = sock.recv(4096)  # within the socket's 8 s: the server's 5 s deadline came first

    assert answer.startswith(b"HTTP/1.0 408")


def test_metrics_answers_only_get_on_its_path(metrics_port: tuple[DaemonMetrics, int]) -> None:
    _, port = metrics_port

    def ask(raw: bytes) -> bytes:
        with socket.create_connection(("127.0.0.1", port), timeout=3.0) as sock:
            sock.sendall(raw)
            return sock.recv(256)

    assert ask(b"POST /metrics HTTP/1.1\r\nHost: x\r\n\r\n").startswith(b"HTTP/1.0 405")
    assert ask(b"GET /secret HTTP/1.1\r\nHost: x\r\n\r\n").startswith(b"HTTP/1.0 404")
    assert ask(b"HEAD /metrics HTTP/1.1\r\nHost: x\r\n\r\n").startswith(b"HTTP/1.0 200")


# --- the owner against a flooding group member (issue 24, #9) ---------------------------------
_FLOOD = """
import os, socket, sys, time
os.setgid(65534); os.setuid(65534)  # nobody, a member of the socket's group nogroup
path, seconds = sys.argv[1], float(sys.argv[2])
idle = []
for _ in range(100):  # idle connections, held to the end
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.connect(path); idle.append(s)
    except OSError:
        s.close()
n, end = 0, time.monotonic() + seconds
while time.monotonic() < end:  # connect and close, as fast as it can
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.settimeout(0.5)
    try:
        s.connect(path); n += 1
    except OSError:
        pass
    s.close()
print(n)
"""


@pytest.mark.skipif(os.geteuid() != 0, reason="a second, unprivileged user needs root to become it")
def test_the_owner_gets_status_while_a_group_member_floods_with_empty_and_idle_connections() -> None:
    # 25 000 connects in 10 s made 8 of 16 of root's status calls fail: each empty connection
    # was dispatched to the 4 workers as a request
    folder = Path(tempfile.mkdtemp(prefix="flood-"))
    folder.chmod(0o711)  # nobody may reach the socket, not list the folder
    srv = ControlSocketServer(SocketConfig(mode=0o660, group="nogroup"), folder / "control.sock", _echo)
    srv.start()
    try:
        flooder = subprocess.Popen([sys.executable, "-c", _FLOOD, str(srv.path), "6"], stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True)  # fmt: skip
        wait_for(lambda: srv.counters.empty > 200 or flooder.poll() is not None, 10, "the flood under way")
        answers = []
        for _ in range(16):
            try:
                answers.append(request(srv.path, {"cmd": "status"}, timeout_s=5.0))
            except ControlSocketError as exc:
                answers.append({"ok": False, "error": str(exc)})
        out, err = flooder.communicate(timeout=30)
        counters = srv.counters
    finally:
        srv.close()
        shutil.rmtree(folder, ignore_errors=True)
    assert flooder.returncode == 0, err
    assert answers == [{"ok": True, "cmd": "status"}] * 16
    assert int(out) > 200 and counters.empty > 200  # dropped by the selector: no worker spent
    assert counters.privileged >= 16
