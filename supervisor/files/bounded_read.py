"""Read a config-sized text file without trusting what the path points at.

``Path.read_text`` on a config path once blocked forever on a FIFO (and with it every later
reload), read ``/dev/zero`` until memory ran out, and raised a traceback on a symlink loop or a
NUL byte in the path. Here the path must name a regular file, which is read up to a size bound;
everything else is one message saying what the path is. (A file swapped for a FIFO between the
``stat`` and the ``open`` would still block ``check-config``; a reload is bounded anyway by its
validation deadline, see :mod:`supervisor.daemon.reload`.)
"""

from __future__ import annotations

import errno
import stat
from pathlib import Path

from supervisor.errors import ConfigError

# default.yaml is ~17 KB with all its comments; a config 16 times that is not a config
MAX_CONFIG_BYTES = 256 * 1024

_KINDS = ((stat.S_ISDIR, "is a directory, expected a YAML file"),
          (stat.S_ISFIFO, "is a FIFO (named pipe), expected a regular file"),
          (stat.S_ISCHR, "is a character device, expected a regular file"),
          (stat.S_ISBLK, "is a block device, expected a regular file"),
          (stat.S_ISSOCK, "is a socket, expected a regular file"))  # fmt: skip


def read_text_bounded(path: Path | str, source: str, max_bytes: int = MAX_CONFIG_BYTES) -> str:
    """The text of a regular UTF-8 file of at most ``max_bytes``.

    The kind of file is judged before it is opened (``stat`` follows symlinks), so a FIFO is
    never opened: opening one for reading waits for a writer. This is the edge: the config layer
    below it only validates what was read (see the import contracts in ``pyproject.toml``).

    Args:
        path: the file.
        source: the file as named in messages.
        max_bytes: the size bound.

    Raises:
        ConfigError: one ``SOURCE: why`` message: missing, not a regular file, a symlink loop, a
            NUL byte in the path, too large, unreadable or not UTF-8.
    """
    file = Path(path)
    try:
        info = file.stat()
        for test, what in _KINDS:
            if test(info.st_mode):
                raise _unreadable(source, what)
        if not stat.S_ISREG(info.st_mode):
            raise _unreadable(source, "is not a regular file")
        if info.st_size > max_bytes:
            raise _unreadable(source, _too_large(max_bytes))
        with file.open("rb") as handle:
            data = handle.read(max_bytes + 1)  # it may have grown since stat
    except ValueError:
        raise _unreadable(source, "the path contains a NUL byte") from None
    except FileNotFoundError:
        raise _unreadable(source, "file not found") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise _unreadable(source, "symlink loop (too many levels of symbolic links)") from None
        raise _unreadable(source, f"cannot read: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise _unreadable(source, _too_large(max_bytes))
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise _unreadable(source, "not a UTF-8 text file") from None


def _unreadable(source: str, why: str) -> ConfigError:
    return ConfigError([f"{source}: {why}"])


def _too_large(max_bytes: int) -> str:
    return f"larger than {max_bytes // 1024} KiB (a config is a few KB)"
