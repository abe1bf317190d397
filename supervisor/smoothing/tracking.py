"""Identity across frames and the operator choice (pure).

:class:`CentroidTracker` gives each detection (a hand or a person) a track id that survives from
frame to frame: detections are matched greedily to the nearest live track centroid within
``max_distance`` (image widths); unmatched detections open new tracks; a track not seen for
``dropout_s`` is closed and its id never reused.

:class:`OperatorSelector` applies the one operator rule there is (``perception.tracking.operator_rule``
names it and allows no other value yet, so the selector does not read it):

* **largest**: the hand with the largest landmark bounding box, i.e. normally the one closest to
  the camera. The current operator is kept while its box is at least ``keep_ratio`` (0.8) of the
  largest, so two similar hands do not make the choice flicker.
* While the loop says it is executing a command (``hold=True``), the operator never changes:
  if that hand is not seen there is no operator hand at all, and the core's hand-lost timeout
  stops the motion; nobody else's hand can continue it.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

A = TypeVar("A", bound=Hashable)
B = TypeVar("B", bound=Hashable)


def greedy_match(candidates: Iterable[tuple[float, A, B]], max_cost: float) -> list[tuple[A, B]]:
    """Nearest-first greedy matching: the one matcher of hands, persons and their tracks.

    Args:
        candidates: ``(cost, a, b)`` for every pair that may match; pairs of equal cost are
            taken in the order given, so the caller decides which side's order wins a tie.
        max_cost: pairs costing more never match.

    Returns:
        The chosen ``(a, b)`` pairs, cheapest first; each ``a`` and each ``b`` at most once.
    """
    chosen: list[tuple[A, B]] = []
    used_a: set[A] = set()
    used_b: set[B] = set()
    for cost, a, b in sorted(candidates, key=lambda c: c[0]):
        if cost > max_cost or a in used_a or b in used_b:
            continue
        chosen.append((a, b))
        used_a.add(a)
        used_b.add(b)
    return chosen


@dataclass(slots=True)
class _Track:
    track_id: int
    centroid: tuple[float, float]
    last_t: float


class CentroidTracker:
    """Nearest-centroid track ids for one kind of detection."""

    def __init__(self, max_distance: float, dropout_s: float) -> None:
        self._max_distance = max_distance
        self._dropout = dropout_s
        self._tracks: dict[int, _Track] = {}
        self._next_id = 1
        self.closed: tuple[int, ...] = ()  # ids closed by the last update

    @property
    def live_ids(self) -> tuple[int, ...]:
        return tuple(self._tracks)

    def update(self, centroids: Sequence[tuple[float, float]], t: float) -> list[int]:
        """Track ids for this frame's detections (same order as ``centroids``)."""
        stale = [i for i, tr in self._tracks.items() if t - tr.last_t > self._dropout or t < tr.last_t]
        for track_id in stale:
            del self._tracks[track_id]
        candidates = sorted(
            (float(np.hypot(c[0] - tr.centroid[0], c[1] - tr.centroid[1])), d, tr.track_id)
            for d, c in enumerate(centroids)
            for tr in self._tracks.values()
        )
        assigned = dict(greedy_match(candidates, self._max_distance))
        ids: list[int] = []
        for d, c in enumerate(centroids):
            if d in assigned:
                track_id = assigned[d]
            else:
                track_id, self._next_id = self._next_id, self._next_id + 1
            self._tracks[track_id] = _Track(track_id, (float(c[0]), float(c[1])), t)
            ids.append(track_id)
        self.closed = tuple(stale)
        return ids

    def reset(self) -> None:
        self._tracks.clear()
        self.closed = ()


class OperatorSelector:
    """Chooses the operator's track among the hands in view (rule in the module docstring)."""

    def __init__(self, keep_ratio: float = 0.8) -> None:
        self._keep_ratio = keep_ratio
        self.operator: int | None = None

    def choose(self, areas: Mapping[int, float], live_ids: Sequence[int], *, hold: bool) -> int | None:
        """The operator's track id this frame, or ``None``.

        Args:
            areas: track id -> bounding-box area (pixels) of each hand seen this frame.
            live_ids: tracks still open (seen within the dropout time).
            hold: the loop is executing a command: keep the operator whatever happens.
        """
        current = self.operator
        if hold and current is not None:
            return current if current in areas else None
        if not areas:
            if current is not None and current not in live_ids:
                self.operator = None
            return None
        largest = max(areas, key=lambda k: areas[k])
        if current is not None and current in areas and areas[current] >= self._keep_ratio * areas[largest]:
            return current
        self.operator = largest
        return largest

    def order(self, areas: Mapping[int, float], operator: int | None) -> list[int]:
        """Track ids sorted by the operator rule: the operator first, then by area, largest first."""
        return sorted(areas, key=lambda k: (k != operator, -areas[k]))
