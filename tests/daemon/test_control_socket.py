"""The control socket in-process: permissions of the file, the JSON line protocol, client errors.

The cross-user permission test (an allowed and a refused user) runs against the real daemon in
``test_daemon_socket.py``.
"""

from __future__ import annotations

import os
import socket
import stat
from pathlib import Path

import pytest

from supervisor.config.daemon import SocketConfig
from supervisor.daemon.control_socket import ControlSocketServer, PeerCredentials, peer_allowed, request
from supervisor.errors import ControlSocketError


def _echo(req: dict[str, object], peer: PeerCredentials) -> dict[str, object]:
    return {"ok": True, "cmd": req.get("cmd"), "uid": peer.uid, "pid": peer.pid}


@pytest.fixture
def server(tmp_path: Path):  # type: ignore[no-untyped-def]
    srv = ControlSocketServer(SocketConfig(mode=0o660), tmp_path / "run" / "control.sock", _echo)
    srv.start()
    yield srv
    srv.close()


def test_socket_file_is_0660_and_answers_one_json_line(server: ControlSocketServer) -> None:
    mode = server.path.stat().st_mode

    reply = request(server.path, {"cmd": "status"})

    assert stat.S_ISSOCK(mode) and stat.S_IMODE(mode) == 0o660
    assert reply == {"ok": True, "cmd": "status", "uid": os.getuid(), "pid": os.getpid()}


def test_garbage_gets_an_error_reply_and_the_server_keeps_serving(server: ControlSocketServer) -> None:
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as raw:
        raw.connect(str(server.path))
        raw.sendall(b"not json\n")
        answer = raw.recv(4096)

    assert b'"ok": false' in answer
    assert request(server.path, {"cmd": "status"})["ok"] is True


def test_close_removes_the_socket_file(tmp_path: Path) -> None:
    srv = ControlSocketServer(SocketConfig(), tmp_path / "c.sock", _echo)
    srv.start()
    srv.close()

    assert not (tmp_path / "c.sock").exists()


def test_a_stale_socket_of_a_killed_daemon_is_replaced(tmp_path: Path) -> None:
    path = tmp_path / "c.sock"
    stale = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    stale.bind(str(path))
    stale.close()  # file left behind, nobody listening
    srv = ControlSocketServer(SocketConfig(), path, _echo)
    srv.start()
    try:
        assert request(path, {"cmd": "x"})["ok"] is True
    finally:
        srv.close()


def test_a_running_daemon_or_a_regular_file_is_never_replaced(
    server: ControlSocketServer, tmp_path: Path
) -> None:
    regular = tmp_path / "regular"
    regular.write_text("x")

    with pytest.raises(ControlSocketError, match="already listening"):
        ControlSocketServer(SocketConfig(), server.path, _echo).start()
    with pytest.raises(ControlSocketError, match="not a socket"):
        ControlSocketServer(SocketConfig(), regular, _echo).start()


def test_client_errors_say_what_is_wrong(tmp_path: Path) -> None:
    with pytest.raises(ControlSocketError, match="is the daemon running"):
        request(tmp_path / "missing.sock", {"cmd": "status"})


def test_peer_rule_allows_root_self_and_group_members_only() -> None:
    me = os.geteuid()

    assert peer_allowed(PeerCredentials(1, 0, 0), None)
    assert peer_allowed(PeerCredentials(1, me, 0), None)
    assert not peer_allowed(PeerCredentials(1, 65534, 65534), None)
    assert peer_allowed(PeerCredentials(1, 65534, 4242), 4242)  # primary gid matches
    assert not peer_allowed(PeerCredentials(1, 65534, 65534), 4242)


def test_an_unknown_group_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ControlSocketError, match="no such group 'no-such-group-xyz'"):
        ControlSocketServer(SocketConfig(group="no-such-group-xyz"), tmp_path / "c.sock", _echo)
