"""Hostile config files (issue 10, items 6 and 7): bounded, and one clear message, never a traceback.

Each case runs the real ``check-config`` as a subprocess with a memory limit and a timeout, so an
unbounded read or expansion fails the test instead of the machine.
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
from pathlib import Path

import pytest

_MEMORY_LIMIT = 1 << 30  # the bomb grew ~120 MB/s; a config check needs ~100 MB
_TIMEOUT_S = 20.0


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (_MEMORY_LIMIT, _MEMORY_LIMIT))


def check_config(path: Path | str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "supervisor", "check-config", str(path)], capture_output=True, text=True,
        timeout=_TIMEOUT_S, check=False, preexec_fn=_limit_memory,
    )  # fmt: skip


def _write(tmp_path: Path, text: str, name: str = "c.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def billion_laughs() -> str:
    """Nine levels of ten-fold aliases: ~540 bytes that name 10⁹ scalars."""
    lines = ['a0: &a0 "lol"']
    for level in range(1, 10):
        refs = ", ".join([f"*a{level - 1}"] * 10)
        lines.append(f"a{level}: &a{level} [{refs}]")
    lines.append("gestures: *a9")
    return "\n".join(lines) + "\n"


def _one_clear_error(run: subprocess.CompletedProcess[str], path: Path | str, pattern: str) -> None:
    assert run.returncode == 2, (run.returncode, run.stdout, run.stderr[-2000:])
    assert "Traceback" not in run.stderr, run.stderr[-2000:]
    errors = run.stderr.splitlines()[:-1]  # the last line is the "N error(s)" summary
    assert len(errors) == 1, errors
    assert errors[0].startswith(f"{path}:"), errors
    assert re.search(pattern, errors[0]), errors


def test_an_alias_bomb_is_refused_by_its_expanded_size(tmp_path: Path) -> None:
    text = billion_laughs()
    path = _write(tmp_path, text)

    run = check_config(path)

    assert len(text.encode()) < 600
    _one_clear_error(run, path, r":\d+: a\d\S*: aliases expand to more than 10000 values")


def test_a_fifo_at_the_config_path_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "config.yaml"
    os.mkfifo(fifo)

    run = check_config(fifo)  # nobody ever writes: a blocking open would hang here

    _one_clear_error(run, fifo, r": is a FIFO \(named pipe\), expected a regular file$")


def test_dev_zero_is_refused_without_reading_it() -> None:
    run = check_config("/dev/zero")

    _one_clear_error(run, "/dev/zero", r": is a character device, expected a regular file$")


def test_a_symlink_loop_is_named(tmp_path: Path) -> None:
    loop = tmp_path / "a.yaml"
    os.symlink(tmp_path / "b.yaml", loop)
    os.symlink(loop, tmp_path / "b.yaml")

    run = check_config(loop)

    _one_clear_error(run, loop, r": symlink loop")


def test_a_file_larger_than_a_config_is_refused(tmp_path: Path) -> None:
    path = _write(tmp_path, "# padding\n" * 40_000)

    run = check_config(path)

    _one_clear_error(run, path, r": larger than 256 KiB")


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        pytest.param("daemon:\n  journal:\n    dir: 2024-13-45\n", r":3: daemon\.journal\.dir: .*2024-13-45",
                     id="impossible-date"),
        pytest.param("gestures: " + "[" * 1200 + "]" * 1200 + "\n", r":1: .*nested deeper than",
                     id="nesting-1200"),
        pytest.param("control:\n  rate_hz: " + "9" * 5000 + "\n", r":2: control\.rate_hz: .*digits",
                     id="int-5000-digits"),
        pytest.param('daemon:\n  journal:\n    dir: "/var/lib/a\\0b"\n', r":3: daemon\.journal\.dir: .*NUL",
                     id="nul-in-path"),
        pytest.param("daemon:\n  socket:\n    group: no-such-group-xyz\n",
                     r":3: daemon\.socket\.group: no such group 'no-such-group-xyz'", id="unknown-group"),
        pytest.param("control:\n  rate_hz: 30\x01\n", r":2: YAML syntax error: control character U\+0001",
                     id="control-character-gives-its-line"),
        pytest.param('acknowledge:\n  long_watchdogs: "short"\n',
                     r":2: acknowledge\.long_watchdogs: 'short' is too short \(at least 10 characters\)",
                     id="short-acknowledgement"),
    ],
)  # fmt: skip
def test_values_that_used_to_traceback_or_pass_check_but_kill_run_give_one_message(
    tmp_path: Path, text: str, pattern: str
) -> None:
    path = _write(tmp_path, text)

    run = check_config(path)

    _one_clear_error(run, path, pattern)


def test_a_small_slow_file_is_refused_in_bounded_work(tmp_path: Path) -> None:
    # 254 KB of nested empty flow sequences under an unknown key: within the size and nesting
    # bounds, and once 4-11 s of check-config (10 s of CPU a reload)
    from test_config_fuzz import slow_parse

    path = _write(tmp_path, slow_parse(254_000))
    assert 250_000 < path.stat().st_size <= 256 * 1024
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    run = check_config(path)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)

    _one_clear_error(run, path, r":1: more YAML than a config has \(over 10000 tokens")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    assert cpu < 2.0, f"check-config spent {cpu:.1f} s of CPU"  # CPU, not wall: load does not count
