"""The local control socket: ``status``, ``reset`` and ``reload`` as one JSON line each way.

Only a unix socket; nothing listens on a network address for control. Access is limited twice:
the socket file is ``0660`` (owner and the configured group; connect needs write permission), and
each connection's peer credentials (``SO_PEERCRED``) are checked against the daemon's user, root
and the configured group, so a socket file with wrong permissions still refuses strangers.

Protocol: the client sends one line ``{"cmd": "status"}`` (or ``reset`` / ``reload``), the daemon
answers one line ``{"ok": true, ...}`` or ``{"ok": false, "error": "..."}`` and closes.
"""

from __future__ import annotations

import contextlib
import errno
import grp
import json
import logging
import os
import pwd
import socket
import stat
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from supervisor.config.daemon import SocketConfig
from supervisor.daemon.bounded_server import BoundedServer, Limits, ServerCounters
from supervisor.errors import ControlSocketError
from supervisor.files.json_lines import nesting_depth

log = logging.getLogger(__name__)

MAX_REQUEST_BYTES = 4096
MAX_REQUEST_DEPTH = 8  # requests are flat objects; json.loads recurses once per level
REQUEST_DEADLINE_S = 2.0  # from connect to the request's newline, however the bytes trickle in
_BACKLOG = 64
_REFUSAL_LOG_INTERVAL_S = 5.0
# 64 connections may be sending at once (a newer one evicts the oldest); 4 replies in progress
# (a reset waits for the next tick, a reload for its verdict), 8 more queued, then "busy"
LIMITS = Limits(
    max_request_bytes=MAX_REQUEST_BYTES, request_deadline_s=REQUEST_DEADLINE_S, send_timeout_s=2.0,
    max_pending=64, workers=4,
)  # fmt: skip


@dataclass(frozen=True, slots=True)
class PeerCredentials:
    """Who is on the other end of a connection (from ``SO_PEERCRED``)."""

    pid: int
    uid: int
    gid: int

    @property
    def user(self) -> str:
        try:
            return pwd.getpwuid(self.uid).pw_name
        except KeyError:
            return str(self.uid)


Handler = Callable[[dict[str, object], PeerCredentials], dict[str, object]]


def peer_credentials(conn: socket.socket) -> PeerCredentials:
    """Read ``SO_PEERCRED`` of a connected unix socket."""
    raw = conn.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i"))
    pid, uid, gid = struct.unpack("3i", raw)
    return PeerCredentials(pid, uid, gid)


def resolve_group(name: str | None) -> int | None:
    """The gid of a configured group name (or numeric id).

    Raises:
        ControlSocketError: the group does not exist.
    """
    if name is None:
        return None
    if name.isdigit():
        return int(name)
    try:
        return grp.getgrnam(name).gr_gid
    except KeyError:
        raise ControlSocketError(f"daemon.socket.group: no such group '{name}'") from None


def make_socket_dir(directory: Path, group_gid: int | None) -> None:
    """Create the socket's directory if missing: ``0750`` with the socket's group when one is
    configured (its members must traverse it to connect), else ``0700``. A directory that
    exists (systemd's ``RuntimeDirectory=``, ``$XDG_RUNTIME_DIR``) is left as it is.

    Raises:
        OSError: it cannot be created, chmod-ed or chown-ed.
    """
    if directory.is_dir():
        return
    directory.mkdir(parents=True, exist_ok=True)
    if group_gid is not None:
        os.chown(directory, -1, group_gid)
    os.chmod(directory, 0o750 if group_gid is not None else 0o700)  # whatever the umask was


def peer_allowed(peer: PeerCredentials, group_gid: int | None) -> bool:
    """Root, the daemon's own user, and members of the configured group are allowed."""
    if peer.uid in (0, os.geteuid()):
        return True
    if group_gid is None:
        return False
    if peer.gid == group_gid:
        return True
    try:
        entry = pwd.getpwuid(peer.uid)
    except KeyError:
        return False
    return group_gid in os.getgrouplist(entry.pw_name, entry.pw_gid)


class ControlSocketServer:
    """Serves the control socket (a :class:`~supervisor.daemon.bounded_server.BoundedServer`).

    A connection's peer is checked right after ``accept``, before any byte of its request is
    read: a refused user costs one ``getsockopt`` and one short reply. A request is one line of
    at most :data:`MAX_REQUEST_BYTES`, nested at most :data:`MAX_REQUEST_DEPTH` deep, complete
    within :data:`REQUEST_DEADLINE_S` of the connect. The handler runs in a small worker pool
    and must be thread-safe towards the control loop (the daemon's handler only reads a snapshot
    or posts a request the loop picks up at its next tick).
    """

    def __init__(self, cfg: SocketConfig, path: Path, handler: Handler) -> None:
        self._cfg = cfg
        self.path = path
        self._handler = handler
        self._group_gid = resolve_group(cfg.group)
        self._server: BoundedServer | None = None
        self._last_refusal_log = float("-inf")
        self.served = 0

    @property
    def alive(self) -> bool:
        """The serving thread runs; false after it died (the daemon reports that as a fault)."""
        return self._server is not None and self._server.alive

    @property
    def refused(self) -> int:
        return self._server.counters.refused if self._server is not None else 0

    @property
    def counters(self) -> ServerCounters:
        return self._server.counters if self._server is not None else ServerCounters()

    def start(self) -> None:
        """Create the socket file with its permissions and start serving.

        Raises:
            ControlSocketError: the path is taken by another daemon or by a non-socket file, or
                the socket cannot be created, chmod-ed or chown-ed.
        """
        self._remove_stale()
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        old_umask = os.umask(0o177)  # the file is born 0600; no window with wider permissions
        try:
            make_socket_dir(self.path.parent, self._group_gid)
            sock.bind(str(self.path))
        except OSError as exc:
            sock.close()
            raise ControlSocketError(
                f"cannot create control socket {self.path}: {exc.strerror or exc} "
                "(set daemon.socket.path to a writable place)"
            ) from None
        finally:
            os.umask(old_umask)
        try:
            if self._group_gid is not None:
                os.chown(self.path, -1, self._group_gid)
            os.chmod(self.path, self._cfg.mode)
        except OSError as exc:
            sock.close()
            with contextlib.suppress(OSError):
                self.path.unlink()
            raise ControlSocketError(
                f"cannot set owner/mode of {self.path}: {exc.strerror or exc} "
                f"(is the daemon's user a member of group '{self._cfg.group}'?)"
            ) from None
        sock.listen(_BACKLOG)
        self._server = BoundedServer(
            sock, name="control-socket", terminator=b"\n", limits=LIMITS,
            admit=self._admit, answer=self._answer, reject=_reject,
            privileged=lambda conn: is_owner(conn),  # noqa: PLW0108 - looked up per call (tests patch it)
        )  # fmt: skip
        self._server.start()
        log.info("control socket %s (mode %#o, group %s)", self.path, self._cfg.mode, self._cfg.group)

    def close(self) -> None:
        """Stop serving and remove the socket file."""
        if self._server is not None:
            self._server.close()
            self._server = None
            with contextlib.suppress(OSError):
                self.path.unlink()

    def _remove_stale(self) -> None:
        try:
            mode = self.path.lstat().st_mode
        except FileNotFoundError:
            return
        except OSError as exc:
            raise ControlSocketError(f"cannot inspect {self.path}: {exc.strerror}") from None
        if not stat.S_ISSOCK(mode):
            raise ControlSocketError(f"{self.path} exists and is not a socket; refusing to replace it")
        probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        probe.settimeout(0.5)
        try:
            probe.connect(str(self.path))
        except OSError:
            self.path.unlink()  # nobody answers: a leftover of a killed daemon
            return
        finally:
            probe.close()
        raise ControlSocketError(f"another daemon is already listening on {self.path}")

    def _admit(self, conn: socket.socket) -> bytes | None:
        peer = peer_credentials(conn)
        if peer_allowed(peer, self._group_gid):
            return None
        now = time.monotonic()
        if now - self._last_refusal_log >= _REFUSAL_LOG_INTERVAL_S:
            self._last_refusal_log = now
            log.warning("control socket: refused uid %d (%s), pid %d", peer.uid, peer.user, peer.pid)
        return _encode({"ok": False, "error": f"permission denied for user {peer.user}"})

    def _answer(self, data: bytes, conn: socket.socket) -> bytes:
        request = parse_request(data)
        if isinstance(request, str):
            return _encode({"ok": False, "error": request})
        reply = self._handler(request, peer_credentials(conn))
        self.served += 1
        return _encode(reply)


def is_owner(conn: socket.socket) -> bool:
    """Root or the daemon's own user: served on their own slots and worker, whatever others do."""
    return peer_credentials(conn).uid in (0, os.geteuid())


def parse_request(data: bytes) -> dict[str, object] | str:
    """One request line as a JSON object, or why it is not one (never raises)."""
    line = data.split(b"\n", 1)[0].strip()
    if len(line) > MAX_REQUEST_BYTES:
        return f"request longer than {MAX_REQUEST_BYTES} bytes"
    if nesting_depth(line) > MAX_REQUEST_DEPTH:
        return f"request nested deeper than {MAX_REQUEST_DEPTH} levels"
    try:
        request = json.loads(line or b"null")
    except (ValueError, RecursionError):  # RecursionError only if the depth check were wrong
        return "expected one JSON object line"
    return request if isinstance(request, dict) else "expected one JSON object line"


_REJECTIONS = {
    "timeout": f"no complete request line within {REQUEST_DEADLINE_S:g} s",
    "too_large": f"request longer than {MAX_REQUEST_BYTES} bytes",
    "busy": "the daemon is busy answering other requests; try again",
    "internal": "internal error (see the daemon's log)",
}


def _reject(why: str) -> bytes:
    return _encode({"ok": False, "error": _REJECTIONS.get(why, why)})


def _encode(reply: dict[str, object]) -> bytes:
    return json.dumps(reply, default=str).encode() + b"\n"


def _connect_within(sock: socket.socket, path: Path, deadline: float) -> None:
    # a unix socket's connect fails at once with EAGAIN while the daemon's backlog is full (other
    # clients connecting at that moment): try again until the deadline
    while True:
        try:
            sock.connect(str(path))
            return
        except BlockingIOError:
            if time.monotonic() >= deadline:
                raise TimeoutError from None
            time.sleep(0.02)


def request(path: Path, payload: dict[str, object], timeout_s: float = 5.0) -> dict[str, object]:
    """Client side: send one request to the daemon and return its reply.

    Raises:
        ControlSocketError: no socket, no daemon, no permission, a timeout or a garbled reply,
            each with a message that says which.
    """
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.settimeout(timeout_s)
    try:
        _connect_within(sock, path, time.monotonic() + timeout_s)
        sock.sendall(json.dumps(payload).encode() + b"\n")
        data = b""
        while not data.endswith(b"\n"):
            chunk = sock.recv(65536)
            if not chunk:
                break
            data += chunk
    except FileNotFoundError:
        raise ControlSocketError(f"no control socket at {path}: is the daemon running?") from None
    except PermissionError:
        raise ControlSocketError(
            f"permission denied on {path}: your user must be the daemon's user or in its "
            "configured group (daemon.socket.group)"
        ) from None
    except ConnectionRefusedError:
        raise ControlSocketError(f"no daemon is listening on {path}") from None
    except TimeoutError:
        raise ControlSocketError(f"the daemon did not answer within {timeout_s:g} s") from None
    except OSError as exc:
        if exc.errno == errno.ENOTSOCK:
            raise ControlSocketError(f"{path} is not a socket") from None
        raise ControlSocketError(f"cannot talk to the daemon on {path}: {exc.strerror or exc}") from None
    finally:
        sock.close()
    try:
        reply = json.loads(data)
    except ValueError:
        raise ControlSocketError(f"garbled reply from the daemon on {path}") from None
    if not isinstance(reply, dict):
        raise ControlSocketError(f"garbled reply from the daemon on {path}")
    return reply
