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
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from supervisor.config.daemon import SocketConfig
from supervisor.errors import ControlSocketError

log = logging.getLogger(__name__)

MAX_REQUEST_BYTES = 4096
_CLIENT_TIMEOUT_S = 2.0
_REFUSAL_LOG_INTERVAL_S = 5.0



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
    """Serves the control socket from one background thread.

    The handler runs in that thread and must be thread-safe towards the control loop (the
    daemon's handler only reads a snapshot or posts a request the loop picks up at its next tick).
    """

    def __init__(self, cfg: SocketConfig, path: Path, handler: Handler) -> None:
        self._cfg = cfg
        self.path = path
        self._handler = handler
        self._group_gid = resolve_group(cfg.group)
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self._last_refusal_log = 0.0
        self.refused = 0
        self.served = 0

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
        sock.listen(8)
        sock.settimeout(0.2)
        self._sock = sock
        self._thread = threading.Thread(target=self._serve, name="control-socket", daemon=True)
        self._thread.start()
        log.info("control socket %s (mode %#o, group %s)", self.path, self._cfg.mode, self._cfg.group)

    def close(self) -> None:
        """Stop serving and remove the socket file."""
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(2.0)
            self._thread = None
        if self._sock is not None:
            self._sock.close()
            self._sock = None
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

    def _serve(self) -> None:
        assert self._sock is not None
        while not self._stopping.is_set():
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                if self._stopping.is_set():
                    return
                time.sleep(0.1)
                continue
            with conn:
                try:
                    self._serve_one(conn)
                except OSError as exc:  # a client that hangs up early must not stop the server
                    log.debug("control client error: %s", exc)

    def _serve_one(self, conn: socket.socket) -> None:
        conn.settimeout(_CLIENT_TIMEOUT_S)
        peer = peer_credentials(conn)
        request = _read_request(conn)  # read first: a client refused mid-send would see EPIPE
        if not peer_allowed(peer, self._group_gid):
            self.refused += 1
            now = time.monotonic()
            if now - self._last_refusal_log >= _REFUSAL_LOG_INTERVAL_S:
                self._last_refusal_log = now
                log.warning("control socket: refused uid %d (%s), pid %d", peer.uid, peer.user, peer.pid)
            _send(conn, {"ok": False, "error": f"permission denied for user {peer.user}"})
            return
        if request is None:
            _send(conn, {"ok": False, "error": "expected one JSON object line"})
            return
        try:
            reply = self._handler(request, peer)
        except Exception as exc:  # a handler bug must not kill the socket thread
            log.exception("control socket handler failed")
            reply = {"ok": False, "error": f"internal error: {exc}"}
        self.served += 1
        _send(conn, reply)


def _read_request(conn: socket.socket) -> dict[str, object] | None:
    data = b""
    while b"\n" not in data and len(data) < MAX_REQUEST_BYTES:
        chunk = conn.recv(MAX_REQUEST_BYTES)
        if not chunk:
            break
        data += chunk
    try:
        request = json.loads(data.split(b"\n", 1)[0] or b"null")
    except ValueError:
        return None
    return request if isinstance(request, dict) else None


def _send(conn: socket.socket, reply: dict[str, object]) -> None:
    conn.sendall(json.dumps(reply, default=str).encode() + b"\n")


def request(path: Path, payload: dict[str, object], timeout_s: float = 5.0) -> dict[str, object]:
    """Client side: send one request to the daemon and return its reply.

    Raises:
        ControlSocketError: no socket, no daemon, no permission, a timeout or a garbled reply,
            each with a message that says which.
    """
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.settimeout(timeout_s)
    try:
        sock.connect(str(path))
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
