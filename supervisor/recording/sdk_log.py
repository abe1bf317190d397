"""The Foxglove SDK's own log lines, limited.

The SDK logs (through Python's logging, from Rust) one WARNING per message it cannot write
("error logging message: McapError(AttemptedWriteAfterFailure)"): a full disk would put one line
per recorded message, thousands a recording, in the journal, and journald's rate limit would drop
the daemon's own lines with them. The recorder counts the failure itself; the SDK's repeated
lines go through a :class:`~supervisor.log_limit.LogLimiter`.
"""

from __future__ import annotations

import logging
import threading
import time

from supervisor.log_limit import LogLimiter, suffix

SDK_LOGGERS = ("foxglove", "foxglove.log_sink_set")


class _LimitedLog(logging.Filter):
    """Per message text (its first 60 characters), a burst of lines, then one every 30 s."""

    def __init__(self) -> None:
        super().__init__("gesture-supervisor")
        self._limiter = LogLimiter(burst=3, gap_s=30.0)
        self._lock = threading.Lock()

    def filter(self, record: logging.LogRecord) -> bool:
        with self._lock:
            left_out = self._limiter.admit(record.getMessage()[:60], time.monotonic())
        if left_out is None:
            return False
        if left_out:
            record.msg = f"{record.getMessage()}{suffix(left_out)}"
            record.args = None
        return True


_FILTER = _LimitedLog()


def limit_sdk_log() -> None:
    """Put the SDK's loggers behind the limiter (idempotent; set-up path)."""
    for name in SDK_LOGGERS:
        sdk_logger = logging.getLogger(name)
        if _FILTER not in sdk_logger.filters:
            sdk_logger.addFilter(_FILTER)
