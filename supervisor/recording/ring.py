"""The recorder's memory: the last seconds of messages, bounded by time and by bytes."""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Iterable

from supervisor.recording.messages import Item


class RingBuffer:
    """Items of the last ``horizon_s`` seconds (by the newest item's time), at most ``max_bytes``.

    Thread-safe: the loop, the perception thread and the frame encoder append; the loop takes
    snapshots. Appending is O(1) amortised and never blocks on I/O (tick-path).
    """

    def __init__(self, horizon_s: float, max_bytes: int) -> None:
        self.horizon_s = horizon_s
        self.max_bytes = max_bytes
        self._items: deque[Item] = deque()
        self._bytes = 0
        self._newest = float("-inf")
        self._lock = threading.Lock()
        self.evicted_for_space = 0  # items dropped before their time because of max_bytes

    def extend(self, items: Iterable[Item]) -> None:
        with self._lock:
            for item in items:
                self._items.append(item)
                self._bytes += item.size
                self._newest = max(self._newest, item.t)
            self._evict()

    def _evict(self) -> None:
        oldest_kept = self._newest - self.horizon_s
        items = self._items
        while items and (items[0].t < oldest_kept or self._bytes > self.max_bytes):
            gone = items.popleft()
            self._bytes -= gone.size
            if gone.t >= oldest_kept:
                self.evicted_for_space += 1

    def snapshot(self) -> list[Item]:
        """Everything held now, unsorted: a C-level copy of references, cheap enough for the tick."""
        with self._lock:
            return list(self._items)

    def between(self, start: float, end: float) -> list[Item]:
        """The items with ``start <= t <= end``, in time order (a copy)."""
        return select(self.snapshot(), start, end)

    @property
    def size_bytes(self) -> int:
        return self._bytes

    def __len__(self) -> int:
        return len(self._items)


def select(items: list[Item], start: float, end: float) -> list[Item]:
    """The items with ``start <= t <= end`` in time order (frames and landmarks arrive late from
    other threads, so the ring is only roughly ordered)."""
    chosen = [item for item in items if start <= item.t <= end]
    chosen.sort(key=lambda item: item.t)
    return chosen
