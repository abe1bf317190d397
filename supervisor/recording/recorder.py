"""The incident recorder: the seconds around every e-stop, fault and reset, one MCAP file each.

It is a :class:`~supervisor.recording.capture.Sink` (messages go into a
:class:`~supervisor.recording.ring.RingBuffer`) and a loop observer (``on_tick`` sees the core's
events). An incident starts at a transition into e-stop, a fault appearing, an operator reset
(accepted or refused) or :meth:`IncidentRecorder.request` (``gesture-supervisor record``); a
second one within the first's ``after_s`` joins it, and a fault or a refused reset that opened or
joined one less than ``buffer_s`` ago opens none (counted as ``suppressed``: its moment is in
that recording).
``after_s`` later, by the loop's own time,
the incident is handed to the writer thread: a bounded queue, so a burst of incidents drops
recordings (counted) instead of growing memory, and the tick never waits for a disk.

The writer takes the buffer's messages from ``buffer_s`` before to ``after_s`` after the first
trigger, writes them to ``<name>.mcap.partial`` and renames it, so a file named ``.mcap`` is
always complete. A failed write (a full disk) removes the partial file and is counted; then the
oldest recordings beyond ``max_recordings``, ``max_age_days`` and ``max_total_mb`` are removed.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import queue
import re
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

from supervisor.recording import topics
from supervisor.recording.messages import Item
from supervisor.recording.ring import RingBuffer, select
from supervisor.recording.store import SUFFIX, prune

if TYPE_CHECKING:
    from supervisor.config.recorder import RecorderConfig
    from supervisor.runtime.control_loop import TickRecord

log = logging.getLogger(__name__)
QUEUE_SIZE = 2  # incidents waiting for the writer; more at once are dropped and counted
_LOG_EVERY_S = 30.0
_TRIGGER_ORDER = ("estop", "fault", "reset", "request")


@dataclass(slots=True)
class Incident:
    """One recording in the making."""

    trigger: str  # estop | fault | reset | request
    cause: str
    t: float  # loop time of the first trigger
    wall: float  # its wall time (s since the epoch)
    until: float  # loop time the recording ends
    causes: list[str] = field(default_factory=list)  # every trigger that joined, in order
    # the ring's content when it was handed over (taken on the tick: the loop may run faster
    # than real time, and the ring moves on while the writer works)
    items: list[Item] = field(default_factory=list)


def _triggers(record: TickRecord) -> list[tuple[str, str]]:
    found = []
    for event in record.result.events:
        data = event.data
        if event.kind == "transition" and data.get("to") == "estop":
            found.append(("estop", str(data.get("cause"))))
        elif event.kind == "fault":  # a failsafe rule became active (its name is the cause)
            found.append(("fault", str(data.get("cause"))))
        elif event.kind == "reset" and data.get("reason") != "not latched":
            # an operator reset, accepted or refused (why it was refused is the interesting part)
            found.append(("reset", "accepted" if data.get("accepted") else "refused"))
    # a stop rule's fault event comes before its transition: the incident is named for the e-stop
    return sorted(found, key=lambda trigger: _TRIGGER_ORDER.index(trigger[0]))


def incident_name(incident: Incident) -> str:
    """``incident-20261223T223512.345Z-estop-estop_gesture``: sortable, and says what happened."""
    stamp = datetime.fromtimestamp(incident.wall, UTC).strftime("%Y%m%dT%H%M%S.%f")[:-3] + "Z"
    cause = re.sub(r"[^A-Za-z0-9_]+", "_", incident.cause)[:40]
    return f"incident-{stamp}-{incident.trigger}-{cause}"


class IncidentRecorder:
    """Ring buffer + triggers + writer thread (see the module docstring)."""

    def __init__(self, cfg: RecorderConfig, directory: Path) -> None:
        self.cfg = cfg
        self.dir = directory
        self.ring = RingBuffer(cfg.buffer_s + cfg.after_s, int(cfg.max_buffer_mb * 1024 * 1024))
        self._open: Incident | None = None
        self._requested: str | None = None
        self._lock = threading.Lock()
        self._jobs: queue.Queue[Incident | None] = queue.Queue(maxsize=QUEUE_SIZE)
        self._thread = threading.Thread(target=self._write_loop, name="recorder-writer", daemon=True)
        self._last_error_log = float("-inf")
        self.last_written: Path | None = None
        self.last_error: str | None = None
        self.written: list[Path] = []
        # a repeating trigger (fault, refused reset) -> loop time it last opened or joined one
        self._repeat_seen: dict[str, float] = {}
        self.counters = {"recordings": 0, "dropped": 0, "failed": 0, "removed": 0, "suppressed": 0}

    def start(self) -> IncidentRecorder:
        from supervisor.recording.sdk_log import limit_sdk_log  # noqa: PLC0415

        limit_sdk_log()
        self._thread.start()
        return self

    # --- any thread -----------------------------------------------------------------------
    def offer(self, items: Sequence[Item]) -> None:
        self.ring.extend(items)

    def request(self, who: str = "operator") -> dict[str, object]:
        """An incident now (``gesture-supervisor record``); the loop opens it at its next tick."""
        with self._lock:
            self._requested = who
        span = f"the last {self.cfg.buffer_s:g} s and the next {self.cfg.after_s:g} s"
        return {"ok": True, "recording": span, "dir": str(self.dir)}

    def stats(self) -> dict[str, object]:
        """For ``status``: where, how many, what was lost."""
        return {"dir": str(self.dir), **self.counters,
                "buffered_messages": len(self.ring), "buffered_mb": round(self.ring.size_bytes / 2**20, 2),
                "ring_evicted_for_space": self.ring.evicted_for_space,
                "last": self.last_written.name if self.last_written else None,
                "last_error": self.last_error}  # fmt: skip

    # --- loop thread ----------------------------------------------------------------------
    def on_tick(self, record: TickRecord) -> None:
        """Open, extend or hand over an incident (tick-path: no I/O)."""
        now = record.now
        found = _triggers(record)
        with self._lock:
            who, self._requested = self._requested, None
        if who is not None:
            found.append(("request", who))
        for trigger, cause in found:
            self._trigger(trigger, cause, now)
        incident = self._open
        if incident is not None and now >= incident.until:
            self._open = None
            incident.items = self.ring.snapshot()
            self._submit(incident)

    def _trigger(self, trigger: str, cause: str, now: float) -> None:
        incident = self._open
        key = f"{trigger}:{cause}"
        repeats = trigger == "fault" or key == "reset:refused"
        recent = now - self._repeat_seen.get(key, -math.inf) < self.cfg.buffer_s
        if incident is None and repeats and recent:
            # a flapping fault (stale evidence on a loaded machine) or a reset pressed again and
            # again would otherwise fill the disk bound with copies of one moment and push out
            # the e-stop that mattered
            self.counters["suppressed"] += 1
            return
        if repeats:
            self._repeat_seen[key] = now
        if incident is None:
            until = now + self.cfg.after_s
            self._open = Incident(trigger, cause, now, time.time(), until, [f"{trigger}:{cause}"])
            log.info("recorder: incident %s (%s); writing after %.1f s", trigger, cause, self.cfg.after_s)
        else:
            incident.causes.append(key)

    def _submit(self, incident: Incident) -> None:
        try:
            self._jobs.put_nowait(incident)
        except queue.Full:
            self.counters["dropped"] += 1
            log.warning("recorder: writer busy, incident %s (%s) dropped (%d so far)",
                        incident.trigger, incident.cause, self.counters["dropped"])  # fmt: skip

    # --- writer thread --------------------------------------------------------------------
    def _write_loop(self) -> None:
        while True:
            incident = self._jobs.get()
            if incident is None:
                return
            try:
                self._write(incident)
            except Exception:  # the writer must outlive any one recording (a bug here is logged)
                self.counters["failed"] += 1
                log.exception("recorder: writing an incident failed")

    def _write(self, incident: Incident) -> None:
        from supervisor.recording.mcap_file import write_recording  # noqa: PLC0415

        start = incident.t - self.cfg.buffer_s
        items = select(incident.items or self.ring.snapshot(), start, incident.until)
        incident.items = []
        header = {
            "trigger": incident.trigger, "cause": incident.cause, "t": incident.t,
            "wall_time": datetime.fromtimestamp(incident.wall, UTC).isoformat(timespec="milliseconds"),
            "causes": incident.causes, "buffer_s": self.cfg.buffer_s, "after_s": self.cfg.after_s,
            "dropped_messages": self.ring.evicted_for_space,
        }  # fmt: skip
        path = self._free_path(incident_name(incident))
        partial = path.with_name(path.name + ".partial")
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            first = items[0] if items else None
            ns = first.log_time_ns if first is not None else int(incident.wall * 1e9)
            write_recording(partial, [Item(incident.t, ns, topics.INCIDENT, header), *items])
            os.replace(partial, path)
        except Exception as exc:  # a full disk, a removed directory: the recording is lost, not the robot
            self.counters["failed"] += 1
            self.last_error = f"{path.name}: {exc}"
            with contextlib.suppress(OSError):
                partial.unlink(missing_ok=True)
            now = time.monotonic()
            if now - self._last_error_log > _LOG_EVERY_S:
                self._last_error_log = now
                log.error("recorder: %s not written (%d failed so far): %s",
                          path.name, self.counters["failed"], exc)
            return
        self.counters["recordings"] += 1
        self.last_written = path
        self.written.append(path)
        log.info("recorder: wrote %s (%d messages, %.1f MiB)",
                 path, len(items) + 1, path.stat().st_size / 2**20)
        try:
            self.counters["removed"] += len(prune(self.dir, self.cfg, keep=path))
        except OSError as exc:
            log.warning("recorder: could not remove old recordings: %s", exc)

    def _free_path(self, name: str) -> Path:
        path = self.dir / f"{name}{SUFFIX}"
        n = 1
        while path.exists():
            n += 1
            path = self.dir / f"{name}-{n}{SUFFIX}"
        return path

    def close(self, timeout_s: float = 10.0) -> None:
        """Hand over an open incident as it is, let the writer finish, stop it."""
        incident, self._open = self._open, None
        if incident is not None:
            incident.items = self.ring.snapshot()
            self._submit(incident)
        if not self._thread.is_alive():
            return
        try:
            self._jobs.put(None, timeout=timeout_s)
        except queue.Full:
            return
        self._thread.join(timeout_s)
