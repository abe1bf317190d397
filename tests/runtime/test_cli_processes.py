"""``gesture-supervisor demo`` and ``run`` as real subprocesses (python-can ``virtual`` inside them)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

REPO = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "supervisor"]
SCENARIO = """
rate_hz: 30
duration: 60.0
steps:
  - t: 0.0
    reset: true
"""


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONUNBUFFERED": "1"}


def _demo(*args: str) -> str:
    proc = subprocess.run(
        [*CLI, "demo", *args], check=False, cwd=REPO, capture_output=True, text=True, timeout=120, env=_env()
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def _times(out: str) -> list[float]:
    stamps = (line[:8].strip() for line in out.splitlines())
    return [float(stamp) for stamp in stamps if stamp.replace(".", "").isdigit()]


def test_demo_tells_the_story_of_every_gesture_in_under_60_lines() -> None:
    out = _demo()
    lines = out.splitlines()
    assert len(lines) < 60, out
    ordered = [
        "boots latched: estop (startup",  # the start cause first, the drives' absence as extra causes
        "estop -> idle: reset by operator request",
        "sees pointing N (0.95): navigate after 1.0 s",
        "confirming -> executing: pointing N held 1.0 s -> navigate",
        "command navigate N: +0.30 m/s +0.00 rad/s",
        "wheels: left +24446 right +24446 counts/s = +0.30 m/s +0.00 rad/s",  # raw counts beside SI units
        "sees pointing NW (0.93)",
        "sees open_palm (0.90): estop at once",
        "executing -> estop: open_palm -> estop",
        "sees thumbs_up (0.90): reset after 2.0 s",
        "estop -> idle: reset by thumbs_up held 2.0 s",
        "sees peace (0.90): mapped to nothing, ignored",
        "sees fist (0.90): home after 1.0 s",
        "confirming -> home: fist held 1.0 s -> home",
        "home -> idle: home reached",
        "scenario over: the daemon stopped as on SIGTERM, with quick stop and EStop (cause shutdown)",
        "final state idle",
    ]
    positions = [out.find(text) for text in ordered]
    assert -1 not in positions, [t for t, p in zip(ordered, positions, strict=True) if p < 0]
    assert positions == sorted(positions)
    assert "RPDO1" not in out and "0x60FF" not in out  # the frame dump is behind --frames
    times = _times(out)
    assert times == sorted(times) and times[-1] >= 21.0  # never backwards, also at shutdown


def test_demo_frames_shows_the_decoded_bus_in_time_order() -> None:
    out = _demo("--frames")
    for expected in (
        "EStop cause=estop_gesture",
        "Controlword=0x000F ENABLE_OPERATION",
        "Controlword=0x0002 QUICK_STOP",
        "0x60FF Target velocity=",
        "EStop cause=shutdown",
        "sees open_palm",
    ):
        assert expected in out, expected
    assert len(out.splitlines()) < 400  # periodic frames are summarised, not flooded
    times = _times(out)
    assert times == sorted(times)


def test_run_exits_2_with_file_and_line_for_a_bad_scenario(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("rate_hz: 30\nduration: 5\nsteps:\n  - t: 1.0\n    hand: {gesture: wave}\n")
    proc = subprocess.run(
        [*CLI, "run", "--source", f"scenario:{bad}", "--interface", "virtual", "--no-services"],
        check=False, cwd=REPO, capture_output=True, text=True, timeout=60, env=_env(),
    )  # fmt: skip
    assert proc.returncode == 2
    assert f"{bad}:5" in proc.stderr and "Traceback" not in proc.stderr


def test_run_exits_2_for_an_unknown_source_kind() -> None:
    proc = subprocess.run(
        [*CLI, "run", "--source", "telepathy:now", "--interface", "virtual", "--no-services"],
        check=False, cwd=REPO, capture_output=True, text=True, timeout=60, env=_env(),
    )  # fmt: skip
    assert proc.returncode == 2 and "unknown kind" in proc.stderr


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_run_quick_stops_and_exits_0_on_signal(tmp_path: Path, signum: signal.Signals) -> None:
    scenario = tmp_path / "idle.yaml"
    scenario.write_text(SCENARIO)
    bus_log = tmp_path / "bus.log"
    proc = subprocess.Popen(
        [*CLI, "run", "--source", f"scenario:{scenario}", "--interface", "virtual", "--channel", "sig",
         "--no-services", "--bus-log", str(bus_log)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(),
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not (bus_log.exists() and bus_log.stat().st_size > 2000):
            time.sleep(0.1)  # the loop is running once the recording grows
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0, err[-2000:]
    assert "quick stop frames out" in err
    frames = list(can.LogReader(str(bus_log)))
    assert len(frames) > 20
    # the last frames are the final quick stop: an EStop (cause shutdown) and a quick-stop RPDO per drive
    last_ids = {m.arbitration_id for m in frames[-3:]}
    assert last_ids == {0x010, 0x201, 0x202}
    assert all(m.data[:2] == b"\x02\x00" for m in frames[-3:] if m.arbitration_id in (0x201, 0x202))


def test_run_records_evidence_that_run_replays(tmp_path: Path) -> None:
    scenario = tmp_path / "point.yaml"
    scenario.write_text(
        "rate_hz: 10\nduration: 1.0\nsteps:\n  - t: 0.0\n    reset: true\n"
        "  - t: 0.3\n    hand: {gesture: pointing, direction: E, confidence: 0.9}\n"
    )
    log = tmp_path / "evidence.jsonl"
    common = ["--interface", "virtual", "--no-services", "--startup-timeout", "0"]
    first = subprocess.run(
        [*CLI, "run", "--source", f"scenario:{scenario}", "--record-evidence", str(log), *common],
        check=False, cwd=REPO, capture_output=True, text=True, timeout=60, env=_env(),
    )  # fmt: skip
    assert first.returncode == 0, first.stderr[-2000:]
    lines = [json.loads(line) for line in log.read_text().splitlines()]
    assert lines[0].get("reset") is True
    assert any(line.get("hand", {}).get("direction") == "E" for line in lines)
    second = subprocess.run(
        [*CLI, "run", "--source", f"evidence-log:{log}", *common],
        check=False, cwd=REPO, capture_output=True, text=True, timeout=60, env=_env(),
    )  # fmt: skip
    assert second.returncode == 0, second.stderr[-2000:]
    assert "evidence source finished" in second.stderr
