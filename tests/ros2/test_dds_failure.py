"""A DDS that cannot start is logged and counted; the daemon runs on (a real `run` process)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_run_with_a_refused_interface_logs_it_and_runs_to_the_end(tmp_path: Path) -> None:
    config = tmp_path / "c.yaml"
    config.write_text("ros2:\n  enabled: true\n  domain_id: 97\n  interface: nosuchif0\n", encoding="utf-8")
    scenario = tmp_path / "short.yaml"
    scenario.write_text("rate_hz: 30\nduration: 0.5\nsteps:\n  - t: 0.0\n    reset: true\n", encoding="utf-8")
    proc = subprocess.run(
        [sys.executable, "-m", "supervisor", "run", "--config", str(config), "--source",
         f"scenario:{scenario}", "--interface", "virtual", "--channel", "dds-refused", "--no-services",
         "--startup-timeout", "0.1"],
        cwd=REPO, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ros2: DDS not started, the robot runs without it" in proc.stderr
    assert "evidence source finished" in proc.stderr  # the loop ran its whole scenario
    assert "ros2: errors 1" in proc.stderr
