"""The real daemon as a subprocess on this host: status, reset, reload, journal, signals, logs.

See ``harness.py`` for why the drives are silent here (the daemon stays latched with
``drive_config``: waiting for boot-up, a real fault). Every test checks what an operator would
see: the ``status`` command, the ``journal`` command, the exit code and the log.
"""

from __future__ import annotations

import grp
import json
import os
import shutil
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest
from harness import Daemon, cli, wait_for, write_yaml

pytestmark = pytest.mark.slow


@pytest.fixture
def daemons(tmp_path: Path) -> Iterator[list[Daemon]]:
    started: list[Daemon] = []
    yield started
    for daemon in started:
        daemon.stop()


def _start(daemons: list[Daemon], work: Path, *extra: str, **kwargs: object) -> Daemon:
    source = kwargs.pop("source", None)
    daemon_cfg = kwargs.pop("daemon_cfg", None)
    daemon = Daemon(work, daemon_cfg, **kwargs)  # type: ignore[arg-type]
    daemons.append(daemon)
    return daemon.start(*extra, source=source)  # type: ignore[arg-type]


def test_status_shows_latched_state_cause_drives_rates_and_metrics(
    daemons: list[Daemon], tmp_path: Path
) -> None:
    daemon = _start(daemons, tmp_path)

    status = daemon.wait_status(lambda s: s["rates"]["loop_hz"] > 0, "a measured loop rate")
    text = cli("status", "--socket", str(daemon.socket))
    metrics = urllib.request.urlopen(status["metrics"], timeout=5).read().decode()

    # latched by the start, as STATUS= says; what is active now is in faults
    assert status["state"] == "estop" and status["cause"] == "startup"
    # no drive answers: both wait for their boot-up, and are not heard
    assert {"drive_config", "drive_heartbeat_lost"} <= set(status["faults"]) and status["ready"] is False
    assert "waiting for boot-up" in status["fault_reasons"]["drive_config"]
    assert set(status["drives"]) == {"node1", "node2"}
    assert status["metrics"].startswith("http://127.0.0.1:")
    assert text.returncode == 0 and "state:    estop (startup)" in text.stdout
    assert 'gesture_supervisor_state{gesture_supervisor_state="estop"} 1.0' in metrics
    assert 'gesture_supervisor_fault_active{fault="drive_config"} 1.0' in metrics
    for stage in ("bus_read", "source_poll", "core", "bus_write", "tick_to_bus"):
        assert f'gesture_supervisor_stage_latency_seconds_count{{stage="{stage}"}}' in metrics, stage
    assert stat.S_IMODE(daemon.socket.stat().st_mode) == 0o660


def test_reset_with_an_active_fault_is_refused_and_journaled(daemons: list[Daemon], tmp_path: Path) -> None:
    daemon = _start(daemons, tmp_path)

    done = cli("reset", "--json", "--socket", str(daemon.socket))
    reply = json.loads(done.stdout)

    assert done.returncode == 1
    assert reply["result"] == "refused" and "drive_config" in reply["reason"]
    assert reply["state"] == "estop"
    assert daemon.status()["command"]["action"] == "estop"
    records = daemon.journal("--kind", "reset_request")
    assert records and records[-1]["result"] == "refused" and records[-1]["user"] == "root"


def test_control_commands_with_a_broken_config_find_the_socket_and_the_daemon_judges(
    daemons: list[Daemon], tmp_path: Path
) -> None:
    daemon = _start(daemons, tmp_path)
    daemon.config.write_text(daemon.config.read_text() + "\ngestures: {fist: {action: hom}}\n")

    status = cli("status", "--config", str(daemon.config))
    reload = cli("reload", "--config", str(daemon.config))

    # the client reads only daemon.socket from the file; the rest is for the daemon to judge
    assert status.returncode == 0 and "state:" in status.stdout, status.stderr
    assert reload.returncode == 1 and "gestures.fist.action: unknown action 'hom'" in reload.stderr
    assert [r["outcome"] for r in daemon.journal("--kind", "reload")] == ["refused"]  # journalled
    daemon.config.write_text("daemon: {socket: {mode: '0666'}}\n")  # the section the client needs
    broken = cli("status", "--config", str(daemon.config))
    assert broken.returncode == 2 and "daemon.socket.mode" in broken.stderr


def test_a_corrupt_config_at_reload_is_refused_and_the_old_one_stays(
    daemons: list[Daemon], tmp_path: Path
) -> None:
    daemon = _start(daemons, tmp_path)
    good = daemon.config.read_text()
    daemon.config.write_text(good + "\nproximity: {protective_distance_m: -3}\n")

    done = cli("reload", "--socket", str(daemon.socket))

    assert done.returncode == 1
    assert "config.yaml:" in done.stderr and "protective_distance_m" in done.stderr  # file:line: path
    daemon.config.write_text("daemon: [unclosed\n")  # broken YAML, this time by SIGHUP
    daemon.signal(signal.SIGHUP)
    refused = daemon.wait_status(
        lambda s: (s["last_reload"] or {}).get("source") == "sighup", "the SIGHUP verdict"
    )
    assert refused["last_reload"]["outcome"] == "refused" and daemon.alive
    assert refused["status_line"].endswith("; last reload refused (old config in force)")  # STATUS=
    reloads = daemon.journal("--kind", "reload")
    assert [r["outcome"] for r in reloads] == ["refused", "refused"]
    assert "refused" in daemon.log_text() and "old config stays in force" in daemon.log_text()

    daemon.config_data["proximity"] = {"warning_distance_m": 3.0}
    write_yaml(daemon.config, daemon.config_data)
    applied = cli("reload", "--json", "--socket", str(daemon.socket))
    assert applied.returncode == 0, applied.stderr
    assert json.loads(applied.stdout)["outcome"] == "applied"  # e-stop is a safe point
    assert json.loads(applied.stdout)["changed"] == ["proximity.warning_distance_m"]
    after = daemon.status()
    assert after["state"] == "estop" and "reload refused" not in after["status_line"]  # lands latched


def test_sigterm_quick_stops_and_exits_0_with_a_stop_record(daemons: list[Daemon], tmp_path: Path) -> None:
    daemon = _start(daemons, tmp_path)

    daemon.signal(signal.SIGTERM)
    code = daemon.wait(15)

    assert code == 0, daemon.log_text()
    assert "quick stop frames out" in daemon.log_text()
    last = daemon.journal()[-1]
    assert last["kind"] == "stop" and last["cause"] == "SIGTERM" and last["exit_code"] == 0
    assert not daemon.socket.exists()


_SIGTERM_AFTER_SOCKET_UP = """
import os, signal
from supervisor.daemon.services import DaemonServices
from supervisor.cli import main

start = DaemonServices.start
def start_then_sigterm(self):
    start(self)
    os.kill(os.getpid(), signal.SIGTERM)
DaemonServices.start = start_then_sigterm
raise SystemExit(main())
"""


def test_sigterm_during_start_up_stops_as_in_the_loop(daemons: list[Daemon], tmp_path: Path) -> None:
    # The signal is timed by patching, in the daemon's own process (a launcher script), to land
    # in the gap a race would hit only now and then: socket up, drives configured, loop not yet
    # running. Python's default action would kill the process (-15) with the socket left behind.
    launcher = tmp_path / "sigterm_after_socket_up.py"
    launcher.write_text(_SIGTERM_AFTER_SOCKET_UP)
    daemon = Daemon(tmp_path)
    daemons.append(daemon)
    daemon.start("--simulated-drives", launcher=[sys.executable, str(launcher)], wait_socket=False)

    code = daemon.wait(30)

    log = daemon.log_text()
    assert code == 0, log
    assert "SIGTERM during start-up" in log and "quick stop frames out" in log
    last = daemon.journal()[-1]
    assert last["kind"] == "stop" and last["cause"] == "SIGTERM" and last["exit_code"] == 0
    assert not daemon.socket.exists()


def test_sigkill_leaves_a_stale_socket_that_the_next_start_replaces_and_boots_latched(
    daemons: list[Daemon], tmp_path: Path
) -> None:
    first = _start(daemons, tmp_path)
    first.signal(signal.SIGKILL)
    first.wait(10)
    assert first.socket.exists()  # nobody cleaned up

    second = _start(daemons, tmp_path)

    assert second.status()["state"] == "estop"
    # the log is written a moment after the status answers: wait for the line, do not sample
    wait_for(lambda: "last recorded state:" in second.log_text() or "no previous state" in second.log_text(),
             10, "the previous state in the log")  # fmt: skip
    starts = second.journal("--kind", "start")
    assert len(starts) == 2 and starts[-1]["cause"] == "startup"


def test_the_next_start_logs_the_last_recorded_state_and_still_boots_latched(tmp_path: Path) -> None:
    journal = tmp_path / "journal"
    journal.mkdir(parents=True)
    (journal / "journal.jsonl").write_text(
        json.dumps(
            {
                "ts": "2026-01-01T00:00:00.000Z",
                "kind": "transition",
                "from": "confirming",
                "to": "executing",
                "cause": "hold_elapsed",
            }
        )
        + "\n"
    )  # a power cut while executing
    daemon = Daemon(tmp_path)
    try:
        daemon.start()
        status = daemon.status()
    finally:
        daemon.stop()

    assert status["state"] == "estop"
    assert "last recorded state: executing (hold_elapsed)" in daemon.log_text()
    assert "booting latched (startup) regardless" in daemon.log_text()
    start = daemon.journal("--kind", "start")[-1]
    assert start["previous"]["state"] == "executing"


def test_a_finished_scenario_ends_the_daemon_cleanly_or_keeps_it_latched_with_linger(
    daemons: list[Daemon], tmp_path: Path
) -> None:
    ending = Daemon(tmp_path / "ends")
    daemons.append(ending)
    ending.start(source=f"scenario:{ending.scenario(duration=1.0)}", wait_socket=False)
    assert ending.wait(30) == 0, ending.log_text()
    assert ending.journal()[-1]["cause"] == "source finished"

    lingering = Daemon(tmp_path / "lingers")
    daemons.append(lingering)
    lingering.start("--linger", source=f"scenario:{lingering.scenario(duration=1.0)}")
    wait_for(lambda: "evidence source finished" in lingering.log_text(), 30, "the scenario's end")
    lingering.wait_ticks(100)  # 2 s of ticks past the end
    assert lingering.alive
    status = lingering.status()
    assert status["state"] == "estop" and "stale_evidence" in status["causes"]


def test_an_unwritable_journal_is_reported_counted_and_the_daemon_runs_on(
    daemons: list[Daemon], tmp_path: Path
) -> None:
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("a file where the journal directory should be")
    daemon = _start(daemons, tmp_path / "d", daemon_cfg={"journal": {"dir": str(blocker / "journal")}})

    status = daemon.wait_status(lambda s: s["journal"]["lost"] > 0, "lost journal records")
    metrics = urllib.request.urlopen(status["metrics"], timeout=5).read().decode()

    assert status["journal"]["healthy"] is False and "cannot open" in status["journal"]["last_error"]
    assert status["state"] == "estop" and daemon.alive
    assert "gesture_supervisor_journal_healthy 0.0" in metrics
    assert "journal:  FAILING" in cli("status", "--socket", str(daemon.socket)).stdout
    wait_for(lambda: "journal failure" in daemon.log_text(), 10, "the journal failure in the log")
    assert daemon.log_text().count("journal failure") == 1  # reported once, not per record


def test_stop_on_journal_failure_stops_the_daemon(daemons: list[Daemon], tmp_path: Path) -> None:
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("x")
    daemon = Daemon(tmp_path / "d", {"journal": {"dir": str(blocker / "j"), "stop_on_journal_failure": True}})
    daemons.append(daemon)
    daemon.start(wait_socket=False)

    code = daemon.wait(30)

    assert code == 1 and "stop_on_journal_failure is set: stopping" in daemon.log_text()
    assert "quick stop frames out" in daemon.log_text()


@pytest.mark.models
def test_an_unreadable_model_file_refuses_to_start_with_a_clear_message(
    tmp_path: Path, pose_model_path: Path
) -> None:
    bad_model = tmp_path / "hand_landmarker.task"
    bad_model.write_bytes(b"this is not a model")  # root reads any file: unreadable *as a model*
    video = tmp_path / "none.mp4"
    video.write_bytes(b"")
    daemon = Daemon(tmp_path)
    env = {
        "GESTURE_SUPERVISOR_HAND_MODEL": str(bad_model),
        "GESTURE_SUPERVISOR_POSE_MODEL": str(pose_model_path),
    }

    daemon.start(source=f"camera:{video}", env=env, wait_socket=False)
    code = daemon.wait(60)
    log = daemon.log_text()

    assert code == 2, log
    assert "Traceback" not in log
    assert f"hand landmarker model {bad_model}: MediaPipe cannot load it" in log
    assert not daemon.socket.exists()  # refused before any service started


def test_logs_do_not_flood_at_the_control_rate(daemons: list[Daemon], tmp_path: Path) -> None:
    daemon = _start(daemons, tmp_path)
    before = len(daemon.log_text().splitlines())
    daemon.wait_ticks(150)  # 3 s at 50 Hz, however long they take here
    lines = daemon.log_text().splitlines()[before:]

    assert len(lines) < 10, lines


def test_sd_notify_status_and_watchdog_come_from_the_loop(daemons: list[Daemon], tmp_path: Path) -> None:
    notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    notify.bind(str(tmp_path / "notify"))
    notify.settimeout(10)
    try:
        daemon = Daemon(tmp_path / "d")
        daemons.append(daemon)
        daemon.start(env={"NOTIFY_SOCKET": str(tmp_path / "notify"), "WATCHDOG_USEC": "400000"})
        messages: list[str] = []
        wait_for(lambda: messages.append(notify.recv(4096).decode()) or
                 sum("WATCHDOG=1" in m for m in messages) >= 5, 20, "5 watchdog pings")  # fmt: skip
    finally:
        notify.close()

    assert "STATUS=starting" in messages
    assert any(m.startswith("STATUS=estop") or "\nSTATUS=estop" in m for m in messages)
    assert not any("READY=1" in m for m in messages)  # the drives never answered


# --- permissions --------------------------------------------------------------------------------
GROUP = "gsuptest-ops"
ALLOWED = "gsuptest-op"
# our venv's interpreter lives below /root (0700): other users run this stdlib-only client with the
# system python; it speaks the same one-line protocol as `gesture-supervisor status/reset`
CLIENT = (
    "import json,socket,sys\n"
    "s=socket.socket(socket.AF_UNIX); s.settimeout(5)\n"
    "try:\n s.connect(sys.argv[1])\n"
    "except PermissionError: print('EACCES'); sys.exit(3)\n"
    "s.sendall(json.dumps({'cmd': sys.argv[2]}).encode()+b'\\n'); print(s.makefile().readline().strip())\n"
)


def _run_as(user: str, path: Path, cmd: str) -> tuple[int, str]:
    done = subprocess.run(
        ["runuser", "-u", user, "--", "/usr/bin/python3", "-c", CLIENT, str(path), cmd],
        capture_output=True, text=True, timeout=20, check=False,
    )  # fmt: skip
    return done.returncode, done.stdout.strip() + done.stderr.strip()


@pytest.fixture
def public_dir() -> Iterator[Path]:
    # pytest's tmp_path lies below /tmp/pytest-of-root (0700): other users could not reach a socket
    path = Path(tempfile.mkdtemp(prefix="gs-perm-", dir="/tmp"))
    path.chmod(0o755)
    yield path
    shutil.rmtree(path, ignore_errors=True)


@pytest.fixture(scope="module")
def operator_user() -> Iterator[str]:
    if os.geteuid() != 0 or not Path("/usr/bin/python3").exists():
        pytest.skip("permission tests need root (to create a throwaway user) and /usr/bin/python3")
    made = []
    for argv in (["groupadd", "--system", GROUP], ["useradd", "--system", "-M", "-G", GROUP, ALLOWED]):
        done = subprocess.run(argv, capture_output=True, text=True, check=False)
        if done.returncode not in (0, 9):  # 9: already exists (a previous run)
            pytest.skip(f"cannot create test user/group: {done.stderr.strip()}")
        made.append(argv[-1])
    yield ALLOWED
    subprocess.run(["userdel", ALLOWED], capture_output=True, check=False)
    subprocess.run(["groupdel", GROUP], capture_output=True, check=False)


def test_socket_allows_the_configured_group_and_refuses_others(
    daemons: list[Daemon], public_dir: Path, operator_user: str
) -> None:
    daemon = _start(daemons, public_dir, daemon_cfg={"socket": {"group": GROUP}})
    gid = daemon.socket.stat().st_gid

    rc_ok, out_ok = _run_as(operator_user, daemon.socket, "status")
    rc_reset, out_reset = _run_as(operator_user, daemon.socket, "reset")
    rc_no, out_no = _run_as("nobody", daemon.socket, "reset")

    assert gid == int(subprocess.check_output(["getent", "group", GROUP], text=True).split(":")[2])
    assert rc_ok == 0 and json.loads(out_ok)["state"] == "estop"
    assert rc_reset == 0 and json.loads(out_reset)["result"] == "refused"  # same conditions as any reset
    assert rc_no == 3 and out_no == "EACCES"  # the file mode keeps nobody out
    users = [r["user"] for r in daemon.journal("--kind", "reset_request")]
    assert users == [operator_user]


def test_started_by_hand_the_socket_directory_lets_the_group_in(
    daemons: list[Daemon], public_dir: Path, operator_user: str
) -> None:
    # as root without systemd's RuntimeDirectory=: the daemon creates the socket's directory
    socket = public_dir / "run" / "control.sock"
    daemon = Daemon(public_dir, {"socket": {"path": str(socket), "group": GROUP}})
    daemon.socket = socket
    daemons.append(daemon)
    daemon.start()

    directory = socket.parent.stat()
    rc_ok, out_ok = _run_as(operator_user, socket, "status")
    rc_no, out_no = _run_as("nobody", socket, "status")

    assert stat.S_IMODE(directory.st_mode) == 0o750
    assert directory.st_gid == grp.getgrnam(GROUP).gr_gid
    assert rc_ok == 0 and json.loads(out_ok)["state"] == "estop", out_ok  # no "Permission denied"
    assert rc_no == 3 and out_no == "EACCES"


def test_peer_credentials_refuse_a_stranger_even_if_the_file_mode_is_wrong(
    daemons: list[Daemon], public_dir: Path, operator_user: str
) -> None:
    daemon = _start(daemons, public_dir)
    os.chmod(daemon.socket, 0o666)  # an admin's mistake

    rc, out = _run_as("nobody", daemon.socket, "reset")

    assert rc == 0 and json.loads(out) == {"ok": False, "error": "permission denied for user nobody"}
    assert daemon.journal("--kind", "reset_request") == []
    assert "refused uid" in daemon.log_text()


@pytest.mark.models
def test_a_video_source_that_ends_is_a_camera_stall_and_the_daemon_stays_latched(
    daemons: list[Daemon], tmp_path: Path, hand_model_path: Path, pose_model_path: Path
) -> None:
    import cv2
    import numpy as np

    video = tmp_path / "short.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (160, 120))
    for _ in range(10):  # one second of an empty room
        writer.write(np.full((120, 160, 3), 90, np.uint8))
    writer.release()
    env = {
        "GESTURE_SUPERVISOR_HAND_MODEL": str(hand_model_path),
        "GESTURE_SUPERVISOR_POSE_MODEL": str(pose_model_path),
    }
    daemon = Daemon(tmp_path / "d")
    daemons.append(daemon)
    # --linger: a file ends, a camera does not; keep running as with a camera that stopped
    daemon.start("--linger", source=f"camera:{video}", env=env)

    status = daemon.wait_status(lambda s: "camera_stall" in s["faults"], "camera_stall", timeout=60)
    daemon.wait_ticks(50)  # it lingers: a second of ticks later still up, still latched
    later = daemon.status()

    assert status["state"] == "estop" and "camera_stall" in status["causes"]
    assert later["state"] == "estop" and "camera_stall" in later["causes"]
    assert daemon.alive, daemon.log_text()
    assert "camera_stall" in [r["cause"] for r in daemon.journal("--kind", "fault")]
