"""Keep MediaPipe's, LiteRT's and OpenCV's native log lines off the terminal.

MediaPipe 1.x and LiteRT write INFO/WARNING lines straight to file descriptor 2 from C++ when
a landmarker is created and on its first inference; OpenCV and FFmpeg do the same when a device
or file cannot be opened. None of the ``GLOG_*``/``TF_CPP_*`` variables silence them, so setup
code runs inside :func:`quiet_native_stderr`, which points fd 2 at a temporary file for the
duration and logs what was captured at DEBUG level. Setup-path only: it briefly redirects the
whole process's stderr.
"""

from __future__ import annotations

import logging
import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager

import absl.logging
import cv2

_log = logging.getLogger(__name__)


def silence_python_loggers() -> None:
    """Lower absl's and OpenCV's own log levels (their Python-side loggers)."""
    absl.logging.set_verbosity(absl.logging.ERROR)
    # Silent: open failures are reported by our own SourceError, which names the device.
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)


@contextmanager
def quiet_native_stderr() -> Iterator[list[str]]:
    """Capture fd-2 output of native code inside the block.

    Yields:
        A list that, after the block, holds the captured lines (for error messages).
    """
    captured: list[str] = []
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no usable fd 2 (embedded interpreter): nothing to hide
        yield captured
        return
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text = sink.read().decode("utf-8", "replace")
            captured.extend(line for line in text.splitlines() if line.strip())
            if captured:
                _log.debug("native log (%d lines): %s", len(captured), " | ".join(captured[-5:]))
