"""Perception that falls behind the camera sheds optional work in a stated order, and takes it back.

The camera does not wait: a perception thread slower than the frames drops them and its evidence
ages, until the core stops the robot on ``stale_evidence``. Before that, :class:`DegradeGovernor`
drops work, one step per window in which perception was behind, in this order:

=====  ================  ==========================================================================
level  shed               why in this place
=====  ================  ==========================================================================
1      ``far``            hand landmarker on tiles of the frame: the costliest look, and it (like
2      ``close_up``       the next two) runs only when no hand at all is seen, when no hand's
3      ``zoom_out``       gesture is moving the robot: shedding them costs a start, never a stop
                          of a hand the first look has
4      ``second_look``    crops around pose wrists without a hand: a second person's stop palm the
                          palm detector missed; shed only after the looks above
5..    pose every k-th    the person distance (speed and separation monitoring): its rate halves,
       frame              thirds, ... down to ``pose_floor_hz`` and never below
=====  ================  ==========================================================================

Looks the config has switched off are not levels; with ``enabled: false`` nothing is shed, but
perception is still judged and reported (behind, and at its floor: there is nothing to shed).
"Behind" is measured, per window of ``window_s`` (publish time): more than
``behind_drop_fraction`` of the camera's frames dropped, or
capture→evidence p90 above ``behind_latency_s`` (by default, and at most, the envelope's
``pipeline_latency_s``). One level is given back after ``restore_after_s`` without a behind window; one
that falls behind again within two windows of being given back doubles that wait (up to 8×), so
a machine at the edge does not flap every few seconds. At the last level perception is
``at_floor``: what is left is the first look on every frame and pose at its floor, and if that
cannot be kept the evidence goes stale and the core stops the robot.

Pure: time and counts in, the plan out. The camera source feeds it on the perception thread;
:meth:`DegradeGovernor.report` may be read from any thread.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from supervisor.config.perception import DegradeConfig

#: Optional looks in the order they are shed (names as in HandLooks and the timings).
SHED_ORDER = ("far", "close_up", "zoom_out", "second_look")
_MAX_RESTORE_BACKOFF = 8.0
_BOUNCE_WINDOWS = 2  # behind again this soon after a level was given back: it did not fit


@dataclass(frozen=True, slots=True)
class DegradePlan:
    """What perception does on the next frames."""

    looks_off: frozenset[str] = frozenset()
    pose_every: int = 1  # submit every k-th camera frame to the pose model


@dataclass(frozen=True, slots=True)
class DegradeReport:
    """The governor's state for status, metrics and the journal."""

    level: int
    max_level: int
    shed: tuple[str, ...]  # what is off now, in shedding order ("pose 1/3" for the pose rate)
    behind: bool  # the last window was behind
    at_floor: bool  # nothing is left to shed
    drop_fraction: float | None  # of the camera's frames in the last window
    latency_p90_ms: float | None  # capture→evidence, last window
    latency_p99_ms: float | None  # capture→evidence, over the last windows (about 10 s)
    fps_in: float | None  # the camera's measured rate
    changes: int  # levels shed or given back so far
    shedding: bool = True  # perception.degrade.enabled: false measures and reports only

    def as_dict(self) -> dict[str, object]:
        return {
            "level": self.level, "max_level": self.max_level, "shed": list(self.shed),
            "behind": self.behind, "at_floor": self.at_floor,
            "drop_fraction": None if self.drop_fraction is None else round(self.drop_fraction, 3),
            "latency_p90_ms": _round(self.latency_p90_ms), "latency_p99_ms": _round(self.latency_p99_ms),
            "fps_in": _round(self.fps_in), "changes": self.changes, "shedding": self.shedding,
        }  # fmt: skip


def describe(degrade: Mapping[str, Any]) -> str | None:
    """``DegradeReport.as_dict()`` in words ("behind the camera: frame p99 240 ms, ..."), or
    ``None`` when perception keeps up with nothing shed."""
    if not degrade.get("behind") and not degrade.get("level"):
        return None
    numbers = []
    if degrade.get("latency_p99_ms") is not None:
        numbers.append(f"frame p99 {degrade['latency_p99_ms']:.0f} ms")
    if degrade.get("drop_fraction") is not None:
        numbers.append(f"{100 * degrade['drop_fraction']:.0f} % of frames dropped")
    shed = ", ".join(degrade.get("shed") or []) or "nothing"
    if degrade.get("shedding", True):
        numbers.append(f"shed {shed} (level {degrade.get('level')} of {degrade.get('max_level')})")
    else:
        numbers.append("shedding off (perception.degrade.enabled: false)")
    state = "behind the camera" if degrade.get("behind") else "caught up, still degraded"
    floor = " at its floor" if degrade.get("at_floor") and degrade.get("shedding", True) else ""
    return f"{state}{floor}: " + ", ".join(numbers)


def _round(value: float | None) -> float | None:
    return None if value is None else round(value, 1)


class DegradeGovernor:
    """Sheds and restores perception work from measured windows. Not thread-safe: one caller."""

    def __init__(self, cfg: DegradeConfig, looks: tuple[str, ...], envelope_latency_s: float) -> None:
        """``looks``: the optional looks this pipeline has (the others are no levels);
        ``envelope_latency_s``: the latency limit when ``cfg.behind_latency_s`` is null (the
        configured ``proximity.separation.pipeline_latency_s``)."""
        self._cfg = cfg
        self._behind_latency_s = cfg.behind_latency_s or envelope_latency_s
        self._looks = tuple(name for name in SHED_ORDER if name in looks)
        self.level = 0
        self._window_start: float | None = None
        self._frames_at_start = 0
        self._processed = 0
        self._latencies: list[float] = []
        self._recent_p99: list[list[float]] = []  # the last windows' latencies
        self._calm_since: float | None = None
        self._restore_wait = cfg.restore_after_s
        self._restored_at_window: int | None = None
        self._windows = 0
        self._changes = 0
        self._fps_in: float | None = None
        self._behind = False
        self._drop: float | None = None
        self._p90: float | None = None
        self._report = self._build_report()

    # --- the plan --------------------------------------------------------------------------

    @property
    def max_level(self) -> int:
        return len(self._looks) + self._max_pose_every() - 1

    def _max_pose_every(self) -> int:
        if self._fps_in is None or self._fps_in <= 0:
            return 1
        return max(1, math.floor(self._fps_in / self._cfg.pose_floor_hz))

    def plan(self) -> DegradePlan:
        shed_looks = min(self.level, len(self._looks))
        pose_every = 1 + max(0, self.level - len(self._looks))
        return DegradePlan(frozenset(self._looks[:shed_looks]), min(pose_every, self._max_pose_every()))

    # --- the measurement -------------------------------------------------------------------

    def observe(self, now: float, latency_s: float, frames_in: int) -> bool:
        """One frame published at ``now``, ``latency_s`` after its capture; ``frames_in``: the
        camera's frames so far. Returns ``True`` when the level changed (the plan is new)."""
        if self._window_start is None:
            self._window_start, self._frames_at_start = now, frames_in
        self._processed += 1
        self._latencies.append(latency_s)
        elapsed = now - self._window_start
        if elapsed < self._cfg.window_s:
            return False
        changed = self._close_window(now, elapsed, frames_in)
        self._window_start, self._frames_at_start = now, frames_in
        self._processed, self._latencies = 0, []
        return changed

    def _close_window(self, now: float, elapsed: float, frames_in: int) -> bool:
        cfg = self._cfg
        self._windows += 1
        arrived = frames_in - self._frames_at_start
        self._fps_in = arrived / elapsed if arrived > 0 else self._fps_in
        # frames counted at the start were taken in this window too: never below 0
        self._drop = max(0.0, 1.0 - self._processed / arrived) if arrived > 0 else None
        self._p90 = float(np.percentile(self._latencies, 90)) if self._latencies else None
        self._recent_p99 = [*self._recent_p99[-9:], self._latencies]
        self._behind = (self._drop is not None and self._drop > cfg.behind_drop_fraction) or (
            self._p90 is not None and self._p90 > self._behind_latency_s
        )
        before = self.level
        if not cfg.enabled:  # measured and reported, never shed
            self._report = self._build_report()
            return False
        if self._behind:
            self._calm_since = None
            bounced = self._restored_at_window is not None and (
                self._windows - self._restored_at_window <= _BOUNCE_WINDOWS
            )
            if bounced:
                self._restore_wait = min(self._restore_wait * 2, cfg.restore_after_s * _MAX_RESTORE_BACKOFF)
            self._restored_at_window = None
            self.level = min(self.level + 1, self.max_level)
        else:
            self._calm_since = now if self._calm_since is None else self._calm_since
            if self.level > 0 and now - self._calm_since >= self._restore_wait:
                self.level -= 1
                self._calm_since = now
                self._restored_at_window = self._windows
            elif (
                self._restored_at_window is not None
                and self._windows - self._restored_at_window > _BOUNCE_WINDOWS
            ):
                self._restore_wait = cfg.restore_after_s  # it held: the next one waits the base time
        self.level = min(self.level, self.max_level)  # the camera got slower: fewer pose levels
        if self.level != before:
            self._changes += 1
        self._report = self._build_report()
        return self.level != before

    def report(self) -> DegradeReport:
        """As of the last window (any thread may read it: it is replaced whole)."""
        return self._report

    def _build_report(self) -> DegradeReport:
        plan = self.plan()
        shed = [name for name in self._looks if name in plan.looks_off]
        if plan.pose_every > 1:
            shed.append(f"pose 1/{plan.pose_every}")
        recent = [x for window in self._recent_p99 for x in window]
        return DegradeReport(
            level=self.level,
            max_level=self.max_level,
            shed=tuple(shed),
            behind=self._behind,
            at_floor=(self.level >= self.max_level or not self._cfg.enabled) and self._behind,
            drop_fraction=self._drop,
            latency_p90_ms=None if self._p90 is None else self._p90 * 1000,
            latency_p99_ms=float(np.percentile(recent, 99)) * 1000 if recent else None,
            fps_in=self._fps_in,
            changes=self._changes,
            shedding=self._cfg.enabled,
        )


__all__ = ["SHED_ORDER", "DegradeGovernor", "DegradePlan", "DegradeReport", "describe"]
