"""Native libraries' stderr through the log limiter while DDS runs (Cyclone DDS's own warnings).

Cyclone DDS prints one warning per malformed RTPS datagram straight to file descriptor 2 from
its receive thread (3 766 lines from 20 000 datagrams), and under journald's rate limit the
daemon's own fault and reset lines were dropped with them. Cyclone's C API could take a log sink
(``dds_set_log_sink``), but the wheel's bundled libddsc does not export it, so the lines are
taken where they are written: while :class:`NativeStderr` runs, fd 2 is a pipe. The daemon's own
log handler and ``sys.stderr`` write to the real stderr (a duplicate of it), and a thread passes
every line that native code writes through :class:`~supervisor.log_limit.LogLimiter`, keyed by
the line with its numbers masked (one kind of message, one budget; at most :data:`MAX_KINDS`
kinds, the rest share one), counted in :meth:`NativeStderr.counts`.

The pipe (1 MiB) is non-blocking for its writers: if this thread is ever starved that long, the
lines beyond a full pipe are lost (uncounted) rather than Cyclone's receive thread, which also
delivers e-stop samples, waiting on its own warnings. Also lost: lines still in the pipe when
the process dies (a native abort's last words). Python's tracebacks, fatal errors and
faulthandler dumps go to the real stderr.
"""

from __future__ import annotations

import contextlib
import faulthandler
import fcntl
import logging
import os
import re
import sys
import threading
import time
from typing import TextIO

from supervisor.log_limit import LogLimiter, suffix

log = logging.getLogger("supervisor.native")

MAX_KINDS = 64  # distinct kinds of line with their own budget; a peer's strings must not mint more
_PIPE_BYTES = 1024 * 1024
_F_SETPIPE_SZ = 1031  # fcntl.F_SETPIPE_SZ (Linux), not in Python 3.11's fcntl
_MAX_LINE = 4096
_NUMBERS = re.compile(r"[0-9a-fA-F]{2,}|\d+")
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f]")


class NativeStderr:
    """Redirects fd 2 through the limiter between :meth:`start` and :meth:`stop` (set-up path)."""

    def __init__(self) -> None:
        self._limiter = LogLimiter()
        self._lock = threading.Lock()
        self._saved_fd: int | None = None  # the real stderr, to give back to fd 2
        self._real: TextIO | None = None  # the real stderr, for Python's own lines meanwhile
        self._previous_stderr: TextIO | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> bool:
        """Start the redirection; False (and nothing changed) when fd 2 cannot be redirected."""
        try:
            sys.stderr.flush()
            saved = os.dup(2)
            read_fd, write_fd = os.pipe()
        except (OSError, ValueError):
            return False
        with contextlib.suppress(OSError):
            fcntl.fcntl(write_fd, _F_SETPIPE_SZ, _PIPE_BYTES)
        os.set_blocking(write_fd, False)
        real = os.fdopen(os.dup(saved), "w", buffering=1, encoding="utf-8", errors="replace")
        self._previous_stderr, sys.stderr = sys.stderr, real
        self._point_handlers((self._previous_stderr, sys.__stderr__), real)
        if faulthandler.is_enabled():
            faulthandler.enable(file=real)
        os.dup2(write_fd, 2)
        os.close(write_fd)
        self._saved_fd, self._real = saved, real
        self._thread = threading.Thread(target=self._pump, args=(read_fd,), name="native-stderr", daemon=True)
        self._thread.start()
        return True

    def stop(self) -> None:
        """Give fd 2 back; the lines still in the pipe are passed on first (idempotent)."""
        saved, self._saved_fd = self._saved_fd, None
        if saved is None:
            return
        os.dup2(saved, 2)  # the pipe's last writer is gone: the thread reads to EOF and ends
        os.close(saved)
        if self._thread is not None:
            self._thread.join(2.0)
        real, self._real = self._real, None
        if self._previous_stderr is not None:
            sys.stderr = self._previous_stderr
        self._point_handlers((real,), sys.stderr)  # also a handler made meanwhile
        if faulthandler.is_enabled():
            faulthandler.enable(file=sys.stderr)
        if real is not None:
            with contextlib.suppress(OSError):
                real.close()

    def counts(self) -> dict[str, int]:
        """``native_lines`` (every line native code wrote) and ``native_not_logged``."""
        with self._lock:
            return {"native_lines": self._limiter.counts.total(),
                    "native_not_logged": self._limiter.suppressed.total()}  # fmt: skip

    @staticmethod
    def _point_handlers(streams: tuple[object, ...], to: TextIO) -> None:
        for handler in logging.getLogger().handlers:  # the daemon's own lines go around the pipe
            if isinstance(handler, logging.StreamHandler) and handler.stream in streams:
                handler.setStream(to)

    def _pump(self, read_fd: int) -> None:
        with os.fdopen(read_fd, "rb") as pipe:
            for raw in iter(lambda: pipe.readline(_MAX_LINE), b""):
                text = _CONTROL.sub("?", raw.decode("utf-8", "replace").rstrip())
                if not text:
                    continue
                key = _NUMBERS.sub("#", text)[:64]  # one kind of message, whatever its numbers
                with self._lock:
                    if key not in self._limiter.counts and len(self._limiter.counts) >= MAX_KINDS:
                        key = "other"
                    left_out = self._limiter.admit(key, time.monotonic())
                if left_out is not None:
                    log.warning("native: %s%s", text, suffix(left_out))
