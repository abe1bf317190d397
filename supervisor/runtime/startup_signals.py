"""SIGTERM/SIGINT during start-up: remembered and acted on by the loop, not the default death.

Between the first line of ``run`` and the loop's own handlers lie seconds of set-up: models load,
the bus opens, the drives are configured by SDO, the control socket comes up. A SIGTERM there
(systemd stopping a unit that is still starting, a Ctrl-C) would end the process by Python's
default action: no quick-stop frames, no ``stop`` record, the socket file left behind.
:class:`StartupSignals` catches it instead; once the loop exists the stop is handed to it, so the
daemon ends as on any SIGTERM (quick stop, EStop cause ``shutdown``, journal ``stop``, exit 0).

A second signal before the loop exists restores the previous handlers and re-raises it: a set-up
step that hangs (a stream that never opens) can still be interrupted by pressing Ctrl-C again.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
from collections.abc import Callable
from types import FrameType
from typing import Protocol

logger = logging.getLogger(__name__)

_Handler = Callable[[int, FrameType | None], object] | int | None
_SIGNALS = (signal.SIGTERM, signal.SIGINT)


class _Stoppable(Protocol):
    def request_stop(self, reason: str = ..., exit_code: int = ...) -> None: ...


class StartupSignals:
    """Holds SIGTERM/SIGINT from :meth:`install` until :meth:`hand_over` passes them to the loop."""

    def __init__(self) -> None:
        self.pending: str | None = None  # the first signal's name, until a loop takes it
        self._loop: _Stoppable | None = None
        self._previous: dict[signal.Signals, _Handler] = {}

    @classmethod
    def install(cls) -> StartupSignals:
        held = cls()
        if threading.current_thread() is threading.main_thread():  # only there can Python set handlers
            for signum in _SIGNALS:
                held._previous[signum] = signal.getsignal(signum)
                signal.signal(signum, held._on_signal)
        return held

    def hand_over(self, loop: _Stoppable) -> None:
        """From now on a signal stops ``loop``; one that came during set-up stops it at once."""
        self._loop = loop
        if self.pending is not None:
            logger.info("%s during start-up: the loop stops at once (quick stop frames out)", self.pending)
            loop.request_stop(self.pending)

    def restore(self) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous = {}

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        if self._loop is not None:
            self._loop.request_stop(name)
        elif self.pending is None:
            self.pending = name
            logger.warning("%s during start-up: stopping once the loop is up (again to abort now)", name)
        else:  # asked twice: the default action, now
            self.restore()
            os.kill(os.getpid(), signum)
