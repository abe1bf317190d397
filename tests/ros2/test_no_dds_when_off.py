"""With ``ros2.enabled: false`` (the default) nothing DDS is imported: not cyclonedds, not our DDS edge."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

PROBE = """
import json, sys
from supervisor.cli import main
code = main(sys.argv[1:])
loaded = sorted(m for m in sys.modules if m.split('.')[0] == 'cyclonedds' or m.startswith('supervisor.ros2'))
print('LOADED', json.dumps(loaded))
sys.exit(code)
"""


def _loaded_after(*argv: str) -> list[str]:
    cmd = [sys.executable, "-c", PROBE, *argv]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = next(x for x in proc.stdout.splitlines() if x.startswith("LOADED "))
    loaded: list[str] = json.loads(line.removeprefix("LOADED "))
    return loaded


def test_the_demo_with_the_default_config_imports_no_dds() -> None:
    assert _loaded_after("demo") == []


def test_run_with_the_default_config_imports_no_dds(tmp_path: Path) -> None:
    # the bare daemon on the in-process virtual bus for half a second (no drives answer: it stays
    # latched and ends with the scenario, exit 0)
    scenario = tmp_path / "short.yaml"
    scenario.write_text("rate_hz: 30\nduration: 0.5\nsteps:\n  - t: 0.0\n    reset: true\n", encoding="utf-8")
    assert _loaded_after(
        "run", "--source", f"scenario:{scenario}", "--interface", "virtual", "--channel", "no-dds",
        "--no-services", "--startup-timeout", "0.1",
    ) == []  # fmt: skip
