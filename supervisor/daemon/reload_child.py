"""A reload's config validation in a child process with its own CPU, memory and wall bounds.

A reload once validated the file in a thread of the daemon: 254 KB of nested empty flow
sequences took ~10 s of CPU there, and while it held the GIL the control tick starved
(heartbeat gaps up to 2.4 s, the drives' dead-man e-stopped the robot 7 times); validations
that passed their deadline were abandoned and piled up (threads 5 → 12, RSS 48 → 158 MB).

Now one long-lived child (``python -m supervisor.daemon.reload_child``, started with the daemon
so a reload does not pay for the imports) parses and validates each file, one at a time, and
answers with the config as JSON (or the located errors). The child bounds itself: address space
:data:`MEMORY_LIMIT_BYTES`, and :data:`CPU_LIMIT_S` of CPU per file (``RLIMIT_CPU``, raised
before each one: past it the kernel ends the child). The daemon bounds the wall time: no answer
within :data:`WALL_LIMIT_S` and the child is killed (a new one is started for the next reload).
The daemon only ever parses its own child's JSON of a config that passed validation, so nothing
of the file itself is parsed in the daemon's process.
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import select
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import IO, NoReturn

from supervisor.config.schema import SupervisorConfig
from supervisor.errors import ConfigError

MEMORY_LIMIT_BYTES = 768 * 1024 * 1024  # address space: the interpreter and pydantic take ~300 MB
CPU_LIMIT_S = 2  # per file; a config validates in ~50 ms, the YAML work bound keeps any in ~0.5 s
WALL_LIMIT_S = 3.5  # per file, within the reload's 4 s deadline
START_LIMIT_S = 30.0  # imports of a fresh child (about 0.5 s on a host, much more in the VM)
MAX_REPLY_BYTES = 4 * 1024 * 1024
_READY = "ready"


class ValidatorChild:
    """The daemon's side: one child, one file at a time (thread-safe, blocking: not for the tick)."""

    def __init__(self, command: list[str] | None = None) -> None:
        # -P: the working directory is not put on sys.path (a root daemon started from a folder
        # others can write must not import their supervisor/ from it)
        self._command = command or [sys.executable, "-P", "-m", "supervisor.daemon.reload_child"]
        self._proc: subprocess.Popen[bytes] | None = None
        self._ready = False  # the child said it has imported what it needs
        self._lock = threading.Lock()
        self.killed = 0  # children killed at the wall limit or ended by their own bounds

    def start(self) -> None:
        """Start the child now (set-up path; does not wait for its imports), so that the first
        reload is quick.

        Raises:
            ConfigError: it cannot be started.
        """
        with self._lock:
            if self._proc is None or self._proc.poll() is not None:
                self._spawn()

    def close(self) -> None:
        with self._lock:
            self._stop()

    def validate(self, path: Path) -> SupervisorConfig:
        """``path`` loaded and checked as ``run`` would (:func:`load_checked_config`), in the child.

        Raises:
            ConfigError: the file is invalid (its located errors), or the child passed a bound.
        """
        with self._lock:
            proc = self._ensure_running()
            assert proc.stdin is not None and proc.stdout is not None
            try:
                proc.stdin.write((json.dumps(str(path)) + "\n").encode())
                proc.stdin.flush()
            except OSError:
                self._end(f"{path}: the validation process is gone")
            reply = _read_line(proc.stdout, time.monotonic() + WALL_LIMIT_S)
            if reply is None:
                self._end(f"{path}: validation did not finish within {WALL_LIMIT_S:g} s (stopped)")
            if reply == "":
                self._end(f"{path}: validation passed its CPU or memory bound (the validating process ended)")
        try:
            answer = json.loads(reply)
            if answer["ok"]:
                return SupervisorConfig.model_validate(answer["config"])
            errors = [str(e) for e in answer["errors"]]
        except (ValueError, KeyError, TypeError) as exc:
            errors = [f"{path}: validation gave no usable answer ({exc})"]
        raise ConfigError(errors or [f"{path}: refused"])

    # --- the child process -----------------------------------------------------------------
    def _ensure_running(self) -> subprocess.Popen[bytes]:
        if self._proc is None or self._proc.poll() is not None:
            self._spawn()
        proc = self._proc
        assert proc is not None and proc.stdout is not None
        if not self._ready:
            if _read_line(proc.stdout, time.monotonic() + START_LIMIT_S) != _READY:
                self._end(f"the validation process did not start within {START_LIMIT_S:g} s")
            self._ready = True
        return proc

    def _spawn(self) -> None:
        self._stop()
        try:
            self._proc = subprocess.Popen(self._command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                          stderr=subprocess.DEVNULL, close_fds=True)  # fmt: skip
        except OSError as exc:
            raise ConfigError([f"cannot start the validation process: {exc.strerror or exc}"]) from None
        self._ready = False

    def _end(self, message: str) -> NoReturn:
        self.killed += 1
        self._stop()
        raise ConfigError([message + "; the old config stays"])

    def _stop(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        with contextlib.suppress(OSError):
            proc.kill()
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=5.0)
        for stream in (proc.stdin, proc.stdout):
            if stream is not None:
                with contextlib.suppress(OSError):
                    stream.close()


def _read_line(stream: IO[bytes], deadline: float) -> str | None:
    """One line from ``stream`` by ``deadline``: the line, ``""`` at EOF, None on timeout or a line
    over :data:`MAX_REPLY_BYTES`."""
    fd = stream.fileno()
    data = bytearray()
    while not data.endswith(b"\n"):
        left = deadline - time.monotonic()
        if left <= 0 or len(data) > MAX_REPLY_BYTES:
            return None
        ready, _, _ = select.select([fd], [], [], left)
        if not ready:
            return None
        chunk = os.read(fd, 65536)
        if not chunk:
            return ""
        data += chunk
    return data[:-1].decode("utf-8", "replace")


def _serve() -> None:
    """The child: bound itself, then answer one JSON line per path line until stdin closes."""
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))
    with contextlib.suppress(OSError):  # if the unit's memory runs out, the kernel takes this, not the daemon
        Path("/proc/self/oom_score_adj").write_text("1000")
    import supervisor.safety.envelope  # noqa: F401, PLC0415 - its imports (scipy) before the first file's CPU bound
    from supervisor.daemon.config_checks import load_checked_config  # noqa: PLC0415 - imported within the bound

    out = sys.stdout.buffer
    out.write((_READY + "\n").encode())
    out.flush()
    for line in sys.stdin.buffer:
        used = resource.getrusage(resource.RUSAGE_SELF)
        spent = int(used.ru_utime + used.ru_stime) + 1
        resource.setrlimit(resource.RLIMIT_CPU, (spent + CPU_LIMIT_S, resource.RLIM_INFINITY))
        try:
            cfg = load_checked_config(Path(json.loads(line)))
            answer: dict[str, object] = {"ok": True, "config": cfg.model_dump(mode="json")}
        except ConfigError as exc:
            answer = {"ok": False, "errors": exc.errors}
        except MemoryError:
            answer = {"ok": False, "errors": [f"validation needed more than {MEMORY_LIMIT_BYTES >> 20} MiB"]}
        except Exception as exc:  # anything a broken file can raise: a refusal, never a crash
            answer = {"ok": False, "errors": [f"{type(exc).__name__}: {exc}"]}
        out.write((json.dumps(answer) + "\n").encode())
        out.flush()


if __name__ == "__main__":
    _serve()
