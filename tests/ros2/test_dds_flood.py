"""Cyclone DDS's own warnings go through the log limiter (issue 24, #4).

20 000 malformed RTPS datagrams once gave 3 766 lines of Cyclone warnings on the daemon's
stderr, and under journald's rate limit the daemon's own fault and reset lines were dropped with
them. A real ``run`` process on loopback, in a domain of this test run; and the redirection
itself (:mod:`supervisor.runtime.native_stderr`) in a child process, whose fd 2 it may take.
"""

from __future__ import annotations

import os
import queue
import re
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DATAGRAMS = 2000


def test_a_flood_of_malformed_datagrams_is_counted_and_logged_a_few_times(tmp_path: Path) -> None:
    pytest.importorskip("cyclonedds", reason="the [ros2] extra (cyclonedds) is not installed")
    domain = 150 + os.getpid() % 80
    config = tmp_path / "c.yaml"
    config.write_text(f"ros2:\n  enabled: true\n  domain_id: {domain}\n  interface: lo\n  multicast: false\n"
                      "  peers: ['127.0.0.1']\n", encoding="utf-8")  # fmt: skip
    scenario = tmp_path / "hold.yaml"
    scenario.write_text("rate_hz: 30\nduration: 6.0\nsteps:\n  - t: 0.0\n    reset: true\n", encoding="utf-8")
    command = [sys.executable, "-m", "supervisor", "run", "--config", str(config), "--source",
               f"scenario:{scenario}", "--interface", "virtual", "--channel", f"flood-{os.getpid()}",
               "--no-services", "--startup-timeout", "0.1"]  # fmt: skip
    proc = subprocess.Popen(command, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lines: queue.Queue[str] = queue.Queue()
    seen: list[str] = []
    assert proc.stderr is not None
    stream = proc.stderr
    reader = threading.Thread(target=lambda: [lines.put(x.rstrip("\n")) for x in stream], daemon=True)
    reader.start()
    deadline = time.monotonic() + 60
    while not any("ros2: publishing on domain" in x for x in seen):
        assert time.monotonic() < deadline and proc.poll() is None, "\n".join(seen)[-3000:]
        try:
            seen.append(lines.get(timeout=1.0))
        except queue.Empty:
            continue
    base = 7400 + 250 * domain  # Cyclone's port mapping: discovery and data ports of indices 0..2
    ports = [base + 10 + offset for offset in range(6)]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        for i in range(DATAGRAMS):
            sender.sendto(b"RTPS\x02\x01\x01\x0f" + os.urandom(40), ("127.0.0.1", ports[i % len(ports)]))
    proc.wait(timeout=120)
    reader.join(10)
    while not lines.empty():
        seen.append(lines.get())
    text = "\n".join(seen)
    assert proc.returncode == 0, text[-3000:]
    malformed = [x for x in seen if "malformed packet" in x]
    assert 1 <= len(malformed) <= 6, text[-3000:]  # Cyclone noticed, and it reached the log a few times
    assert all(" WARNING supervisor.native: native: " in x for x in malformed)  # none past the limiter
    counted = re.search(r"native_lines (\d+)", text)
    # a third reach the two ports of participant index 0 (the kernel may drop a few more)
    assert counted is not None and int(counted.group(1)) >= DATAGRAMS // 4, text[-3000:]


_CHILD = r"""
import logging, os, sys
from supervisor.runtime.native_stderr import MAX_KINDS, NativeStderr
logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
native = NativeStderr()
assert native.start()
for i in range(1000):
    os.write(2, b"recv: malformed packet received from vendor 1.15 <%08x>\n" % i)
os.write(2, b"\x1b[2Jterminal escape\n")
for i in range(3 * MAX_KINDS):  # kinds that differ in letters, not numbers: a peer's strings
    name = "".join(chr(ord("g") + int(d)) for d in f"{i:04d}")
    os.write(2, f"topic {name}: type mismatch\n".encode())
os.write(2, b"half a line, no newline")
logging.getLogger("supervisor.own").warning("fault drive_heartbeat_lost")
print("traceback-free", file=sys.stderr)
native.stop()
print(native.counts(), flush=True)
os.write(2, b"after stop, straight to stderr\n")
"""


def test_native_lines_are_counted_limited_and_python_s_own_go_around() -> None:
    command = [sys.executable, "-c", _CHILD]
    done = subprocess.run(command, check=False, cwd=REPO, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    err = done.stderr.splitlines()
    assert "supervisor.own: fault drive_heartbeat_lost" in err  # the daemon's own line, unlimited
    assert "traceback-free" in err  # sys.stderr goes around the pipe too
    assert sum("malformed packet" in x for x in err) == 5  # one kind: its burst, then counted only
    assert len([x for x in err if x.startswith("supervisor.native:")]) <= 5 * 65 + 1  # 64 kinds + "other"
    assert "supervisor.native: native: ?[2Jterminal escape" in err  # no control character reaches the log
    assert "supervisor.native: native: half a line, no newline" not in err  # an 'other' kind: over budget
    assert "after stop, straight to stderr" in err  # fd 2 given back
    assert "'native_lines': 1194" in done.stdout
