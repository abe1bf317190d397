"""``gesture-supervisor status`` as a newcomer meets it: right after ``run &`` it waits for the
daemon instead of failing, says so once, then shows the pose, the wheel speeds and that the
drives are simulated; with nobody starting it gives up after ``--wait`` and says why."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from harness import CLI, REPO, Daemon, cli

pytestmark = pytest.mark.slow


@pytest.fixture
def daemon(tmp_path: Path) -> Iterator[Daemon]:
    started = Daemon(tmp_path / "d")
    yield started
    started.stop()


def test_status_with_no_daemon_gives_up_after_wait_and_says_why(tmp_path: Path) -> None:
    done = cli("status", "--socket", str(tmp_path / "nobody.sock"), "--wait", "1")
    assert done.returncode == 1 and done.stdout == ""
    assert "no daemon answering on" in done.stderr and "waiting up to 1 s" in done.stderr
    assert "(no daemon started within --wait)" in done.stderr
    once = cli("status", "--socket", str(tmp_path / "nobody.sock"), "--wait", "0")
    assert once.returncode == 1 and "waiting" not in once.stderr  # --wait 0: ask once


def test_status_started_before_the_daemon_waits_and_shows_pose_wheels_and_simulated_drives(
    daemon: Daemon,
) -> None:
    scenario = daemon.scenario(steps=[
        {"t": 0.0, "reset": True},
        {"t": 0.5, "hand": {"gesture": "pointing", "direction": "N", "confidence": 0.95}},
    ])  # fmt: skip
    # the README's order: `run ... &`, then `status` at once, before the socket exists
    status = subprocess.Popen(
        [*CLI, "status", "--socket", str(daemon.socket), "--wait", "60"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
    )  # fmt: skip
    daemon.start("--simulated-drives", source=f"scenario:{scenario}", wait_socket=False)
    out, err = status.communicate(timeout=90)
    assert status.returncode == 0, err
    assert "still starting" in err or "no daemon answering" in err  # said once, on stderr
    assert "drives:   SIMULATED (in this process, --simulated-drives)" in out
    # at its first tick the drives may not have reported yet (a CI run: uptime 0.0 s): the
    # lines are there and say so; the moving status below holds their values
    assert "pose:     x=" in out or "pose:     - (no odometry yet)" in out
    assert "wheels:   left " in out or "wheels:   -\n" in out
    log = daemon.log_text()  # start-up says what it is doing and how long it took
    assert "start-up: source ready after" in log and "(start-up took" in log
    # and once it drives, the pose and the wheels say so
    daemon.wait_status(lambda s: (s.get("pose") or {}).get("x_m", 0.0) > 0.05, "the base moving", 30)
    moving = cli("status", "--socket", str(daemon.socket))
    assert "state:    executing" in moving.stdout
    assert "pose:     x=+" in moving.stdout and "(odometry)" in moving.stdout
    wheels = next(line for line in moving.stdout.splitlines() if line.startswith("wheels:"))
    assert "counts/s =" in wheels and "+0.00 m/s" not in wheels, wheels
