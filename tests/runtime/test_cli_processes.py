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


def test_demo_runs_the_builtin_scenario_and_exits_0() -> None:
    proc = subprocess.run(
        [*CLI, "demo"], check=False, cwd=REPO, capture_output=True, text=True, timeout=120, env=_env()
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = proc.stdout
    for expected in (
        "transition estop -> idle (reset)",
        "transition confirming -> executing (hold_elapsed)",
        "transition executing -> estop (estop_gesture)",
        "transition confirming -> home (hold_elapsed)",
        "transition home -> idle (home_reached)",
        "EStop cause=estop_gesture",
        "Controlword=0x000F ENABLE_OPERATION",
        "Controlword=0x0002 QUICK_STOP",
        "0x60FF Target velocity=",
        "pose x=",
        "final state idle",
    ):
        assert expected in out, expected
    assert len(out.splitlines()) < 400  # periodic frames are summarised, not flooded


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
