"""``run --simulated-drives``: the real daemon as a subprocess with the demo's two simulated drives
in its own process, so a newcomer without CAN hardware sees it reset, drive and e-stop.

Without the flag the drives are silent on this host and every reset is refused (see
``harness.py``); here the scenario's reset is accepted, pointing drives the base and the open
palm latches an e-stop that the operator then resets over the control socket.
"""

from __future__ import annotations

import signal
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest
from harness import Daemon, cli, wait_for

from supervisor.files.journal import RECORD_KINDS

pytestmark = pytest.mark.slow


@pytest.fixture
def daemon(tmp_path: Path) -> Iterator[Daemon]:
    started = Daemon(tmp_path)
    yield started
    started.stop()


def _transitions(daemon: Daemon) -> list[tuple[str, str, str]]:
    return [(r["from"], r["to"], r["cause"]) for r in daemon.journal("--kind", "transition")]


def test_simulated_drives_reset_navigate_and_estop_then_an_operator_reset(daemon: Daemon) -> None:
    scenario = daemon.scenario(steps=[
        {"t": 0.0, "reset": True},
        {"t": 0.5, "hand": {"gesture": "pointing", "direction": "N", "confidence": 0.95}},
        {"t": 2.5, "hand": {"gesture": "open_palm", "confidence": 0.9}},
        {"t": 3.0, "hand": None},
    ])
    daemon.start("--simulated-drives", source=f"scenario:{scenario}")

    daemon.wait_status(lambda s: s["state"] == "estop" and "estop_gesture" in s["causes"], "e-stop", 30)
    wait_for(lambda: ("executing", "estop", "estop_gesture") in _transitions(daemon), 30, "journal", 0.5)
    assert _transitions(daemon)[:4] == [
        ("estop", "idle", "reset"),  # accepted: the drives answer (refused without them)
        ("idle", "confirming", "gesture_seen"),
        ("confirming", "executing", "hold_elapsed"),
        ("executing", "estop", "estop_gesture"),
    ]
    navigate = [r for r in daemon.journal("--kind", "command") if r["action"] == "navigate"]
    assert navigate and navigate[0]["direction"] == "N" and navigate[0]["linear"] > 0
    log = daemon.log_text()
    for node in (1, 2):  # the drives really powered up for the motion and quick-stopped on the e-stop
        enabled = log.index(f"drive node {node}: switched_on -> operation_enabled")
        assert log.index(f"drive node {node}: operation_enabled -> quick_stop_active") > enabled

    daemon.wait_status(lambda s: not s["faults"] and s["ready"], "the e-stop gesture's fault to clear")
    reset = cli("reset", "--socket", str(daemon.socket))
    assert reset.returncode == 0, reset.stdout + reset.stderr
    assert "reset accepted: estop -> idle" in reset.stdout
    status = daemon.status()
    assert status["state"] == "idle"
    assert status["simulated_drives"] is True  # nobody reads this as a robot (status, journal, metrics)
    assert daemon.journal("--kind", "start")[0]["simulated_drives"] is True
    with urllib.request.urlopen(str(status["metrics"]), timeout=5) as scrape:
        metrics = scrape.read().decode()
    assert "gesture_supervisor_simulated_drives 1.0" in metrics
    # each drive's boot phase: status, metrics and the journal
    assert {side: b["phase"] for side, b in status["drive_boot"].items()} == {
        "left": "configured", "right": "configured"
    }
    for side in ("left", "right"):
        phase = f'gesture_supervisor_drive_boot_phase="configured",side="{side}"'
        assert f"gesture_supervisor_drive_boot_phase{{{phase}}} 1.0" in metrics
        assert f'gesture_supervisor_drive_configurations{{side="{side}"}} 1.0' in metrics
    boots = {(r["side"], r["phase"]) for r in daemon.journal("--kind", "drive_boot")}
    assert {("left", "configured"), ("right", "configured")} <= boots
    assert "boot:     left (node 1): configured; right (node 2): configured" in cli(
        "status", "--socket", str(daemon.socket)
    ).stdout
    assert {d["nmt"] for d in status["drives"].values()} == {"operational"}
    reload = cli("reload", "--socket", str(daemon.socket))
    assert reload.returncode == 0, reload.stderr

    daemon.signal(signal.SIGTERM)
    assert daemon.wait() == 0
    kinds = {r["kind"] for r in daemon.journal()}
    # every kind written is one `journal --help` lists (and `--kind` accepts)
    assert {"start", "ready", "reset_request", "reload", "stop"} <= kinds <= set(RECORD_KINDS)


def test_simulated_drives_refuse_an_explicit_bus(tmp_path: Path) -> None:
    done = cli("run", "--source", "camera:0", "--simulated-drives", "--interface", "socketcan")
    assert done.returncode == 2
    assert "--simulated-drives brings its own virtual bus" in done.stderr
