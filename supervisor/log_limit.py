"""How often a message that a remote peer can cause may reach the log (pure: the caller passes time).

A host on the DDS domain, a device on the CAN bus or a local client of the control socket can
make the daemon want to log as fast as it can send: one WARNING per e-stop sample gave 74 200
lines in 10 s, and under journald's rate limit the daemon's own fault and reset lines were
dropped with them. Every such message goes through one :class:`LogLimiter`, keyed by what
happened: per key a burst of :attr:`burst` lines, then at most one every :attr:`gap_s`; the line
that follows a suppression says how many were left out. Every event is counted whether it was
logged or not (:attr:`counts`), and the counts are shown in metrics and diagnostics, so limiting
the log never hides how often something happened.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field


@dataclass(slots=True)
class _Bucket:
    tokens: float
    at: float
    suppressed: int = 0


@dataclass(slots=True)
class LogLimiter:
    """Token bucket per key (see the module docstring). Not thread-safe: one per thread, or a lock."""

    burst: int = 5
    gap_s: float = 10.0
    counts: Counter[str] = field(default_factory=Counter)  # every event, logged or not
    suppressed: Counter[str] = field(default_factory=Counter)  # events not logged
    _buckets: dict[str, _Bucket] = field(default_factory=dict)

    def admit(self, key: str, now: float) -> int | None:
        """Count one ``key`` event at ``now``; the number suppressed since its last logged line if
        it may be logged now (0 when none were), None when it must not be."""
        self.counts[key] += 1
        bucket = self._buckets.get(key)
        if bucket is None:
            bucket = self._buckets[key] = _Bucket(float(self.burst), now)
        bucket.tokens = min(float(self.burst), bucket.tokens + max(0.0, now - bucket.at) / self.gap_s)
        bucket.at = now
        if bucket.tokens < 1.0:
            bucket.suppressed += 1
            self.suppressed[key] += 1
            return None
        bucket.tokens -= 1.0
        left_out, bucket.suppressed = bucket.suppressed, 0
        return left_out


def suffix(left_out: int) -> str:
    """What a logged line adds after a suppression: ``" (+N similar not logged)"``."""
    return f" (+{left_out} similar not logged)" if left_out else ""
