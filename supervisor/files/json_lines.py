"""JSON lines from files and sockets others can write: bounded in length, depth and type.

``json.loads`` recurses once per nesting level: a line of 100 000 ``[`` raised ``RecursionError``
out of the journal reader, and ``run`` then exited with a traceback at every start. Here a line
is judged before it is parsed (its length, and its nesting counted outside strings), parsed
with every error caught, and kept only when it is the expected shape.
"""

from __future__ import annotations

import json
import os
import stat
from collections.abc import Iterator
from typing import IO


def nesting_depth(line: bytes) -> int:
    """The deepest ``[``/``{`` nesting outside JSON strings: an upper bound for what json.loads
    would accept (so it never recurses deeper than this)."""
    if line.count(b"[") + line.count(b"{") <= 1:
        return min(1, line.count(b"[") + line.count(b"{"))
    depth = deepest = 0
    in_string = escaped = False
    for byte in line:
        if in_string:
            if escaped:
                escaped = False
            elif byte == 0x5C:  # backslash
                escaped = True
            elif byte == 0x22:  # quote
                in_string = False
        elif byte == 0x22:
            in_string = True
        elif byte in (0x5B, 0x7B):  # [ {
            depth += 1
            deepest = max(deepest, depth)
        elif byte in (0x5D, 0x7D):
            depth -= 1
    return deepest


def loads_object(line: bytes, max_depth: int) -> dict[str, object] | None:
    """``line`` as a JSON object, or None: too deep, not JSON, or not an object (never raises)."""
    brackets = line.count(b"[") + line.count(b"{")
    if brackets > max_depth and nesting_depth(line) > max_depth:
        return None
    try:
        value = json.loads(line)
    except (ValueError, RecursionError):  # RecursionError only if the depth check were wrong
        return None
    return value if isinstance(value, dict) else None


def open_regular(path: os.PathLike[str] | str) -> IO[bytes] | None:
    """``path`` opened for reading if it is a regular file (after symlinks), else None.

    Opened non-blocking, so a FIFO never blocks the open, then judged by ``fstat`` on the open
    file: a FIFO, a device (``/dev/zero``), a socket or a directory is never read.

    Raises:
        OSError: it exists but cannot be opened (permissions); FileNotFoundError when it does not.
    """
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            return None
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def bounded_lines(handle: IO[bytes], max_bytes: int) -> Iterator[bytes | None]:
    """The lines of ``handle`` (with their newline, the last one maybe without); None for each
    line longer than ``max_bytes``, which is skipped without ever being held whole."""
    while True:
        line = handle.readline(max_bytes + 1)
        if not line:
            return
        if len(line) <= max_bytes or line.endswith(b"\n"):
            yield line
            continue
        while line and not line.endswith(b"\n"):  # the rest of the long line, chunk by chunk
            line = handle.readline(max_bytes + 1)
        yield None
