"""A request/reply server that no client can stall: one selector thread, bounded everything.

The control socket and the metrics endpoint both speak "one request, one reply, close". Both
used to be served in a way a hostile local client could stall (one connection at a time with a
per-``recv`` timeout; a thread per connection). This server bounds each resource a client can
hold:

* **time**: a whole-request deadline from ``accept`` (not a per-``recv`` timeout), and a total
  send timeout for the reply;
* **memory**: a request is at most ``max_request_bytes``;
* **connections**: at most ``max_pending`` connections may be sending a request; a new one evicts
  the oldest, so a client that opens many idle connections cannot lock a newcomer out;
* **threads**: one selector thread reads every connection; replies are computed in a fixed pool
  of ``workers`` threads (a handler may block, e.g. a reset waits for the next tick), with at most
  ``2 * workers`` replies queued; beyond that a client gets the ``busy`` reply at once. A
  connection that closes without sending anything (connect and close, 25 000 in 10 s) is
  dropped by the selector thread and costs no worker (``empty``);
* **the owner**: a connection that ``privileged`` accepts (the control socket: root and the
  daemon's own user) is kept apart: :data:`PRIVILEGED_PENDING` slots of its own that no other
  connection can evict, and two reply workers of its own (when both are taken, the request
  queues with everyone else's), so an operator group that floods the socket can make its own
  requests ``busy`` but never the owner's ``status``.

A connection is admitted (or refused with a reply) right after ``accept``, before any byte of its
request is read. The selector thread catches every exception of one turn, counts it and goes on;
should it die anyway, :attr:`BoundedServer.alive` turns false, which the daemon reports.
"""

from __future__ import annotations

import contextlib
import logging
import selectors
import socket
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

log = logging.getLogger(__name__)

_SELECT_MAX_S = 0.2
PRIVILEGED_PENDING = 8  # the owner's own connection slots
_OWNER_WORKERS = 2  # the owner's own reply workers (a reload may hold one up to 5 s)
_PRIVILEGED_IN_FLIGHT = 2 * _OWNER_WORKERS  # the owner's replies queued on its own workers
_ACCEPTS_PER_TURN = 64
_DRAIN_S = 0.5


@dataclass(frozen=True, slots=True)
class Limits:
    """What one client may hold (see the module docstring)."""

    max_request_bytes: int
    request_deadline_s: float
    send_timeout_s: float
    max_pending: int
    workers: int


@dataclass(slots=True)
class ServerCounters:
    """Counted per server; ``status`` shows them (``remote.control_socket``), and the metric
    ``remote_events{source="control_socket", kind}`` counts them."""

    accepted: int = 0
    refused: int = 0  # admit() said no
    timed_out: int = 0  # no complete request within the deadline
    too_large: int = 0
    evicted: int = 0  # dropped to make room for a newer connection
    busy: int = 0  # every worker busy and the queue full
    errors: int = 0  # exceptions caught in the selector thread or a handler
    empty: int = 0  # closed without sending a byte: dropped, no worker
    privileged: int = 0  # connections of the owner (its own slots and worker)


# Returns the reply to send before closing when the peer is refused, else None.
Admit = Callable[[socket.socket], bytes | None]
# (the request bytes up to and including the terminator, or all bytes at EOF; the connection)
Answer = Callable[[bytes, socket.socket], bytes]
# (why the request is incomplete: "timeout" | "too_large" | "busy") -> the reply
Reject = Callable[[str], bytes]
# whether a connection is the owner's (its own slots and worker); called right after accept
Privileged = Callable[[socket.socket], bool]


@dataclass(slots=True)
class _Pending:
    conn: socket.socket
    deadline: float
    data: bytearray = field(default_factory=bytearray)
    answered: bool = False  # the reply (a refusal) is sent; read and discard until EOF or deadline
    privileged: bool = False


class BoundedServer:
    """Serves ``listener`` (a bound, listening socket) until :meth:`close`."""

    def __init__(
        self,
        listener: socket.socket,
        *,
        name: str,
        terminator: bytes,
        limits: Limits,
        answer: Answer,
        reject: Reject,
        admit: Admit | None = None,
        privileged: Privileged | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.name = name
        self._listener = listener
        self._terminator = terminator
        self.limits = limits
        self._answer = answer
        self._reject = reject
        self._admit = admit
        self._privileged = privileged
        self._clock = clock
        self.counters = ServerCounters()
        self._pending: dict[int, _Pending] = {}  # fileno -> connection, oldest first
        self._selector = selectors.DefaultSelector()
        self._pool = ThreadPoolExecutor(max_workers=limits.workers, thread_name_prefix=f"{name}-reply")
        self._owner_pool = ThreadPoolExecutor(max_workers=_OWNER_WORKERS, thread_name_prefix=f"{name}-owner")
        self._owner_in_flight = 0
        self._in_flight = 0
        self._in_flight_lock = threading.Lock()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_error_log = float("-inf")

    @property
    def alive(self) -> bool:
        """The selector thread runs (false before :meth:`start`, after :meth:`close`, or if it died)."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        self._listener.setblocking(False)
        self._selector.register(self._listener, selectors.EVENT_READ, None)
        self._thread = threading.Thread(target=self._serve, name=self.name, daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop serving, drop the connections still sending, close the listener."""
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(2.0)
            self._thread = None
        for pending in list(self._pending.values()):
            self._drop(pending)
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._owner_pool.shutdown(wait=False, cancel_futures=True)
        with contextlib.suppress(OSError, ValueError, KeyError):
            self._selector.unregister(self._listener)
        self._selector.close()
        self._listener.close()

    # --- selector thread ------------------------------------------------------------------
    def _serve(self) -> None:
        while not self._stopping.is_set():
            try:
                self._turn()
            except Exception:  # one bad turn must not end the server
                self.counters.errors += 1
                self._log_error("%s: error in the selector thread", self.name)
                time.sleep(0.05)

    def _turn(self) -> None:
        now = self._clock()
        next_deadline = min((p.deadline for p in self._pending.values()), default=now + _SELECT_MAX_S)
        timeout = min(_SELECT_MAX_S, max(0.0, next_deadline - now))
        for key, _ in self._selector.select(timeout):
            if key.fileobj is self._listener:
                self._accept_all()
            else:
                self._read(self._pending.get(key.fd))
        self._expire(self._clock())

    def _accept_all(self) -> None:
        for _ in range(_ACCEPTS_PER_TURN):
            try:
                conn, _ = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # EMFILE and friends: back off, the connection stays in the backlog
                self.counters.errors += 1
                self._log_error("%s: accept failed", self.name)
                time.sleep(0.05)  # the listener stays readable: do not spin on it
                return
            self.counters.accepted += 1
            self._admit_one(conn)

    def _admit_one(self, conn: socket.socket) -> None:
        privileged = False
        if self._privileged is not None:
            try:
                privileged = self._privileged(conn)
            except Exception:
                self.counters.errors += 1
                self._log_error("%s: privilege check failed", self.name)
        if privileged:
            self.counters.privileged += 1
            self._track(conn, privileged=True)
            return
        if self._admit is not None:
            try:
                refusal = self._admit(conn)
            except Exception:
                self.counters.errors += 1
                self._log_error("%s: admission check failed", self.name)
                conn.close()
                return
            if refusal is not None:
                self.counters.refused += 1
                drained = self._track(conn)
                drained.answered = True
                drained.deadline = self._clock() + _DRAIN_S
                _send_now(conn, refusal)
                return
        self._track(conn)

    def _track(self, conn: socket.socket, *, privileged: bool = False) -> _Pending:
        # each class evicts only its own oldest: others' connections never push the owner's out
        same = [p for p in self._pending.values() if p.privileged is privileged]
        if len(same) >= (PRIVILEGED_PENDING if privileged else self.limits.max_pending):
            self.counters.evicted += 1
            self._drop(same[0])
        conn.setblocking(False)
        pending = _Pending(conn, self._clock() + self.limits.request_deadline_s, privileged=privileged)
        self._pending[conn.fileno()] = pending
        self._selector.register(conn, selectors.EVENT_READ, None)
        return pending

    def _read(self, pending: _Pending | None) -> None:
        if pending is None:
            return
        try:
            chunk = pending.conn.recv(self.limits.max_request_bytes + 1 - len(pending.data))
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._drop(pending)
            return
        if pending.answered:
            if not chunk:
                self._drop(pending)
            return
        pending.data += chunk
        end = pending.data.find(self._terminator)
        if end >= 0:
            self._dispatch(pending, bytes(pending.data[: end + len(self._terminator)]))
        elif len(pending.data) > self.limits.max_request_bytes:
            self.counters.too_large += 1
            self._refuse(pending, "too_large")
        elif not chunk and not pending.data.strip():  # closed without a request: nothing to answer
            self.counters.empty += 1
            self._drop(pending)
        elif not chunk:  # EOF: the client sent all it will send
            self._dispatch(pending, bytes(pending.data))

    def _expire(self, now: float) -> None:
        for pending in [p for p in self._pending.values() if p.deadline <= now]:
            if pending.answered:
                self._drop(pending)
            else:
                self.counters.timed_out += 1
                self._refuse(pending, "timeout")

    def _dispatch(self, pending: _Pending, request: bytes) -> None:
        self._forget(pending)
        if pending.privileged and self._dispatch_owner(pending.conn, request):
            return  # else its own workers are busy: it queues with everyone else's
        with self._in_flight_lock:
            full = self._in_flight >= 2 * self.limits.workers
            if not full:
                self._in_flight += 1
        if full:
            self.counters.busy += 1
            _send_and_close(pending.conn, self._reject("busy"))
            return
        try:
            self._pool.submit(self._reply, pending.conn, request)
        except RuntimeError:  # the pool is shut down (closing) or cannot start a thread
            with self._in_flight_lock:
                self._in_flight -= 1
            self.counters.busy += 1
            _send_and_close(pending.conn, self._reject("busy"))

    def _dispatch_owner(self, conn: socket.socket, request: bytes) -> bool:
        """Hand an owner's request to the owner's workers; False when they are all taken."""
        with self._in_flight_lock:
            if self._owner_in_flight >= _PRIVILEGED_IN_FLIGHT:
                return False
            self._owner_in_flight += 1
        try:
            self._owner_pool.submit(self._reply, conn, request, owner=True)
        except RuntimeError:  # shutting down
            with self._in_flight_lock:
                self._owner_in_flight -= 1
            return False
        return True

    def _refuse(self, pending: _Pending, why: str) -> None:
        # answer now, then read and discard what the client still sends until it hangs up (or
        # the drain deadline): closing with unread bytes would reset the connection, and a
        # client that is still sending would see EPIPE instead of the answer
        pending.answered = True
        pending.data = bytearray()
        pending.deadline = self._clock() + _DRAIN_S
        _send_now(pending.conn, self._reject(why))

    def _drop(self, pending: _Pending) -> None:
        self._forget(pending)
        pending.conn.close()

    def _forget(self, pending: _Pending) -> None:
        with contextlib.suppress(KeyError, ValueError, OSError):
            self._selector.unregister(pending.conn)
        with contextlib.suppress(OSError):
            self._pending.pop(pending.conn.fileno(), None)

    # --- worker threads -------------------------------------------------------------------
    def _reply(self, conn: socket.socket, request: bytes, *, owner: bool = False) -> None:
        try:
            conn.setblocking(True)
            conn.settimeout(self.limits.send_timeout_s)  # since 3.5: the total for sendall
            try:
                reply = self._answer(request, conn)
            except Exception:  # a handler bug answers this client, never ends the server
                self.counters.errors += 1
                log.exception("%s: handler failed", self.name)
                reply = self._reject("internal")
            conn.sendall(reply)
        except OSError as exc:  # the client went away or does not read: its problem
            log.debug("%s: reply not sent: %s", self.name, exc)
        finally:
            conn.close()
            with self._in_flight_lock:
                if owner:
                    self._owner_in_flight -= 1
                else:
                    self._in_flight -= 1

    def _log_error(self, message: str, *args: object) -> None:
        now = time.monotonic()
        if now - self._last_error_log >= 5.0:
            self._last_error_log = now
            log.exception(message, *args)


def _send_now(conn: socket.socket, data: bytes) -> None:
    # a short reply fits the socket buffer: never block the selector thread on a client
    with contextlib.suppress(OSError):
        conn.send(data)
        conn.shutdown(socket.SHUT_WR)


def _send_and_close(conn: socket.socket, data: bytes) -> None:
    try:
        conn.setblocking(False)
        _send_now(conn, data)
    finally:
        conn.close()
