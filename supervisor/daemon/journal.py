"""The event journal's writer: append-only JSON lines on disk, fsynced at a bounded interval, rotated.

Every transition, command change, fault, reset, reload and start/stop is one line::

    {"ts": "2026-12-12T06:40:01.123Z", "seq": 17, "t": 12.345, "kind": "transition", "from": "idle", ...}

``ts`` is wall-clock UTC (for people and ``--since``), ``t`` the loop's monotonic time, ``seq`` a
counter per daemon run (a gap shows lost records). The control tick only enqueues a record
(:meth:`EventJournal.record` never blocks); a writer thread writes and ``fsync``s at most every
``flush_interval_s``, so a power cut loses at most that last interval. A journal that cannot be
written is reported (log, counters, :attr:`EventJournal.healthy`) and retried; whether that stops
the robot is the daemon's choice (``daemon.journal.stop_on_journal_failure``).

Hostile disks: a line is one ``write()``; a short write (a full disk) is truncated away again, so
the file never ends in a torn line. After a failure the writer retries every ``_RETRY_S`` and,
once a write succeeds, first writes a ``journal_recovered`` record with the count of lost records.
At each fsync the open file is compared (device, inode) with the file at the path: a deleted or
replaced journal (or directory) is re-created, and the records that went into the orphaned file
since the last check are counted as lost and named in the ``journal_recovered`` record. No
exception ends the writer thread; each one is counted as an error.

Files: ``journal.jsonl`` is current, ``journal.jsonl.1`` the newest rotated, up to ``.N``. The
format (file names, record kinds, ``ts``) and the readers are :mod:`supervisor.files.journal`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import itertools
import json
import logging
import os
import queue
import threading
import time
from dataclasses import dataclass

from supervisor.config.daemon import JournalConfig
from supervisor.daemon.paths import journal_dir
from supervisor.files.journal import JOURNAL_FILE, format_ts

log = logging.getLogger(__name__)

_RETRY_S = 2.0  # how often an unwritable journal is tried again
_STOP = object()


@dataclass(frozen=True, slots=True)
class JournalHealth:
    """What the journal reports about itself (status, metrics)."""

    healthy: bool
    path: str
    written: int
    errors: int  # failed open/write/fsync attempts
    lost: int  # records not written (queue overflow or unwritable)
    last_error: str | None


class EventJournal:
    """Append-only writer of the daemon's event journal.

    Setup-path: :meth:`start`, :meth:`close`. Tick-path: :meth:`record`, :attr:`healthy`.
    """

    def __init__(self, cfg: JournalConfig) -> None:
        self._cfg = cfg
        self.dir = journal_dir(cfg)
        self.path = self.dir / JOURNAL_FILE
        self._queue: queue.Queue[object] = queue.Queue(maxsize=cfg.queue_size)
        self._thread: threading.Thread | None = None
        self._seq = itertools.count(1)  # next() is atomic under the GIL
        self._lock = threading.Lock()
        self._healthy = True
        self._written = 0
        self._errors = 0
        self._lost = 0
        self._last_error: str | None = None
        self._fd: int | None = None
        self._size = 0
        self._unverified = 0  # records written since the file's identity was last checked
        self._unsynced = False
        self._last_sync = 0.0
        self._next_retry = 0.0
        self._lost_since_ok = 0

    # -- control-loop side ------------------------------------------------------------------
    @property
    def healthy(self) -> bool:
        """False while the journal cannot be written (the last attempt failed)."""
        return self._healthy

    def health_dict(self) -> dict[str, object]:
        """:meth:`health` as plain values (the ROS 2 diagnostics, which know no journal type)."""
        return dataclasses.asdict(self.health())

    def health(self) -> JournalHealth:
        """A snapshot of the counters (thread-safe)."""
        with self._lock:
            return JournalHealth(
                self._healthy, str(self.path), self._written, self._errors, self._lost, self._last_error
            )

    def record(self, kind: str, t: float | None = None, **data: object) -> None:
        """Queue one record; never blocks. Tick-path.

        Args:
            kind: record kind (``transition``, ``command``, ``fault``, ``reset``, ``reload`` …).
            t: loop time of the event, if it has one.
            **data: JSON-serialisable fields of the record.
        """
        entry: dict[str, object] = {"ts": format_ts(time.time()), "seq": next(self._seq)}
        if t is not None:
            entry["t"] = round(t, 3)
        entry["kind"] = kind
        entry.update(data)
        try:
            self._queue.put_nowait(entry)
        except queue.Full:
            self._note_lost(1, "journal queue full (writer cannot keep up)")

    # -- lifecycle --------------------------------------------------------------------------
    def start(self) -> None:
        """Open the journal (reporting, not raising, when it cannot) and start the writer thread."""
        self._open(time.monotonic())
        self._thread = threading.Thread(target=self._run, name="journal-writer", daemon=True)
        self._thread.start()

    def flush(self, timeout_s: float = 5.0) -> bool:
        """Wait until every record queued before this call is written and fsynced.

        Setup-path (tests, shutdown): never call it from the tick. Returns False when the writer
        did not get there within ``timeout_s`` (no writer thread, a full queue, a slow disk);
        a record that could not be written counts as lost, as always, not as pending.
        """
        if self._thread is None:
            return False
        done = threading.Event()
        deadline = time.monotonic() + timeout_s
        try:
            self._queue.put(done, timeout=timeout_s)
        except queue.Full:
            return False
        return done.wait(max(0.0, deadline - time.monotonic()))

    def close(self, timeout_s: float = 5.0) -> None:
        """Write what is queued, fsync, close. Safe to call twice."""
        if self._thread is not None:
            self._queue.put(_STOP)
            self._thread.join(timeout_s)
            self._thread = None
        self._close_file()

    # -- writer thread ----------------------------------------------------------------------
    def _run(self) -> None:
        interval = self._cfg.flush_interval_s
        while True:
            try:
                if self._turn(interval):
                    return
            except Exception:  # the writer must never end: count it, report it, go on
                self._fail(time.monotonic(), "journal writer error (see the log)")
                log.exception("journal writer error")
                time.sleep(0.1)

    def _turn(self, interval: float) -> bool:
        timeout = max(0.01, interval) if self._unsynced else 0.5
        try:
            item = self._queue.get(timeout=timeout)
        except queue.Empty:
            item = None
        now = time.monotonic()
        if item is _STOP:
            flushes = self._drain(now)
            self._sync(now)
            for done in flushes:  # flush() calls racing close(): answered once synced
                done.set()
            return True
        if isinstance(item, dict):
            self._write(item, now)
        elif isinstance(item, threading.Event):  # flush(): all before it is written; sync, answer
            self._sync(now)
            item.set()
        if self._unsynced and now - self._last_sync >= interval:
            self._sync(now)
        elif self._fd is None and not self._healthy and now >= self._next_retry:
            self._ensure_open(now)  # recover (and say so) even when nothing new is queued
        return False

    def _drain(self, now: float) -> list[threading.Event]:
        flushes: list[threading.Event] = []
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return flushes
            if isinstance(item, dict):
                self._write(item, now)
            elif isinstance(item, threading.Event):
                flushes.append(item)

    def _write(self, entry: dict[str, object], now: float) -> None:
        if not self._ensure_open(now):
            self._note_lost(1, None)
            return
        line = (json.dumps(entry, separators=(",", ":"), default=str) + "\n").encode("utf-8")
        try:
            if self._size + len(line) > self._cfg.max_bytes and self._size > 0:
                self._rotate(now)
            self._append(line)
        except OSError as exc:
            self._fail(now, f"cannot write {self.path}: {exc.strerror or exc}")
            self._note_lost(1, None)
            return
        with self._lock:
            self._written += 1

    def _append(self, line: bytes) -> None:
        # one write() per line into the kernel (fsync is what the interval bounds); a short write
        # (a full disk) is cut back off, so the file never ends in a torn line
        if self._fd is None:
            raise OSError(errno.EBADF, "journal is not open")
        try:
            written = os.write(self._fd, line)
        except OSError:
            self._truncate_to_last_line()
            raise
        if written != len(line):
            self._truncate_to_last_line()
            raise OSError(errno.ENOSPC, "short write (disk full?)")
        self._size += written
        self._unsynced = True
        self._unverified += 1

    def _truncate_to_last_line(self) -> None:
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, self._size)

    def _sync(self, now: float) -> None:
        if self._fd is None or not self._unsynced:
            return
        try:
            os.fsync(self._fd)
            replaced = self._file_replaced()
        except OSError as exc:
            self._fail(now, f"cannot fsync {self.path}: {exc.strerror or exc}")
            return
        self._unsynced = False
        self._last_sync = now
        if replaced:
            # the directory or file was deleted (or moved away): what went into the old file
            # since the last check is gone with it
            gap = self._unverified
            self._unverified = 0
            self._note_lost(gap, None)
            message = f"{self.path} was deleted or replaced while open; re-created, {gap} records lost"
            self._fail(now, message)
            self._next_retry = now  # re-create at once
            self._ensure_open(now)
        else:
            self._unverified = 0

    def _file_replaced(self) -> bool:
        assert self._fd is not None
        opened = os.fstat(self._fd)
        try:
            current = os.stat(self.path)
        except FileNotFoundError:
            return True
        return (current.st_dev, current.st_ino) != (opened.st_dev, opened.st_ino)

    def _rotate(self, now: float) -> None:
        self._sync(now)
        self._close_file()
        count = self._cfg.rotate_count
        for index in range(count - 1, 0, -1):
            older = self.dir / f"{JOURNAL_FILE}.{index}"
            if older.exists():
                older.replace(self.dir / f"{JOURNAL_FILE}.{index + 1}")
        self.path.replace(self.dir / f"{JOURNAL_FILE}.1")
        if not self._open(now):
            raise OSError(self._last_error or "cannot reopen journal after rotation")

    def _ensure_open(self, now: float) -> bool:
        """An open file, and after a failure episode the ``journal_recovered`` record in it."""
        if self._fd is None and (now < self._next_retry or not self._open(now)):
            return False
        if self._healthy:
            return True
        with self._lock:
            lost = self._lost_since_ok
        record = {"ts": format_ts(time.time()), "kind": "journal_recovered", "lost": lost,
                  "after": self._last_error}  # fmt: skip
        try:
            self._append((json.dumps(record, separators=(",", ":"), default=str) + "\n").encode())
        except OSError as exc:  # still full: stay unhealthy, try again later
            self._fail(now, f"cannot write {self.path}: {exc.strerror or exc}")
            return False
        with self._lock:
            self._healthy = True
            self._lost_since_ok = 0
        log.warning("journal %s writable again; %d records were lost", self.path, lost)
        return True

    def _open(self, now: float) -> bool:
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            self._fd = None
            self._fail(now, f"cannot open {self.path}: {exc.strerror or exc}")
            return False
        self._fd = fd
        self._size = os.fstat(fd).st_size
        self._unverified = 0
        return True

    def _fail(self, now: float, message: str) -> None:
        self._close_file()
        self._next_retry = now + _RETRY_S
        with self._lock:
            self._errors += 1
            self._last_error = message
            first = self._healthy
            self._healthy = False
        if first:  # one line per failure episode, not per record
            log.error("journal failure: %s (records are counted as lost until it recovers)", message)

    def _note_lost(self, count: int, message: str | None) -> None:
        with self._lock:
            self._lost += count
            self._lost_since_ok += count
            if message is not None:
                self._last_error = message
                first = self._healthy
                self._healthy = False
            else:
                first = False
        if first:
            log.error("journal failure: %s", message)

    def _close_file(self) -> None:
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.fsync(self._fd)  # best effort: what reached the kernel, on disk
            with contextlib.suppress(OSError):
                os.close(self._fd)
            self._fd = None
        self._unsynced = False
