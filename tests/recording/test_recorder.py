"""The incident recorder: ``demo --record`` leaves MCAP files that the ``mcap`` reader opens, and
``incidents`` lists and shows them; the ring's bounds, the triggers, and what a broken disk or a
busy writer costs (recordings, counted; never the loop)."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from mcap.reader import make_reader

from supervisor.cli import main
from supervisor.config.recorder import RecorderConfig
from supervisor.recording import topics
from supervisor.recording.messages import Item
from supervisor.recording.recorder import QUEUE_SIZE, IncidentRecorder
from supervisor.recording.ring import RingBuffer
from supervisor.recording.store import prune, recordings
from supervisor.runtime.control_loop import TickRecord
from supervisor.vocabulary import (
    CommandAction,
    Event,
    EvidenceSample,
    MotionCommand,
    State,
    StepResult,
    TickInputs,
)


def _state_item(t: float, size: int = 100) -> Item:
    return Item(t, int(t * 1e9), topics.STATE, {"tick": int(t * 50), "state": "idle"}, size=size)


@pytest.fixture(scope="module")
def demo_recordings(tmp_path_factory: pytest.TempPathFactory) -> Path:
    directory = tmp_path_factory.mktemp("incidents")
    assert main(["demo", "--record", str(directory)]) == 0
    return directory


def test_demo_record_leaves_an_mcap_recording_of_its_open_palm_estop(demo_recordings: Path) -> None:
    files = recordings(demo_recordings)
    estops = [p for p in files if "-estop-" in p.name or "estop_gesture" in p.name]
    assert estops, [p.name for p in files]
    with open(estops[0], "rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        with_schema = [ch for ch in summary.channels.values() if ch.schema_id in summary.schemas]
        assert len(with_schema) >= 3
        assert summary.statistics.message_count >= 50
        incident = next(json.loads(m.data) for _s, _c, m in reader.iter_messages(topics=[topics.INCIDENT]))
        states = [json.loads(m.data)["state"] for _s, _c, m in reader.iter_messages(topics=[topics.STATE])]
        can_frames = sum(1 for _ in reader.iter_messages(topics=[topics.CAN]))
    assert incident["cause"] == "estop_gesture"
    # the seconds before (driving) and after (latched) the open palm are both in it
    assert "executing" in states and states[-1] == "estop"
    assert can_frames > 100  # every frame in and out, not a sample
    assert {summary.schemas[ch.schema_id].name for ch in with_schema} >= {
        "gesture_supervisor.State", "gesture_supervisor.CanFrame", "foxglove.PoseInFrame"}


def test_incidents_list_json_lists_the_demo_recordings(
    demo_recordings: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    assert main(["incidents", "list", str(demo_recordings), "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [entry["name"] + ".mcap" for entry in listed] == [p.name for p in recordings(demo_recordings)]
    estop = next(entry for entry in listed if entry["cause"] == "estop_gesture")
    assert estop["messages"] >= 50 and estop["channels"][topics.CAN] > 100


def test_incidents_show_summarises_without_frames(
    demo_recordings: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    sheet = tmp_path / "sheet.png"
    argv = ["incidents", "show", "estop_gesture", "--dir", str(demo_recordings), "--sheet", str(sheet)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "transition    from=executing to=estop cause=estop_gesture" in out
    assert "contact sheet: none (no camera frames" in out and not sheet.exists()  # a scenario has no camera


def test_incidents_export_writes_every_message(demo_recordings: Path, tmp_path: Path) -> None:
    assert main(["incidents", "export", "last", str(tmp_path / "out"), "--dir", str(demo_recordings)]) == 0
    lines = (tmp_path / "out" / "messages.jsonl").read_text().splitlines()
    with open(recordings(demo_recordings)[-1], "rb") as handle:
        summary = make_reader(handle).get_summary()
    assert summary is not None and summary.statistics is not None
    assert len(lines) == summary.statistics.message_count


def test_incidents_on_an_unknown_name_says_so(
    demo_recordings: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["incidents", "show", "no-such-thing", "--dir", str(demo_recordings)]) == 2
    assert "no recording 'no-such-thing'" in capsys.readouterr().err


def test_the_ring_keeps_its_horizon_and_its_byte_bound() -> None:
    ring = RingBuffer(horizon_s=2.0, max_bytes=10_000)
    ring.extend(_state_item(t / 10) for t in range(100))  # 10 s of items, 100 B each
    kept = ring.between(-1, 100)
    assert kept[0].t == pytest.approx(7.9) and kept[-1].t == pytest.approx(9.9)
    ring.extend([_state_item(10.0, size=9_950)])  # one big item pushes the rest out early
    assert ring.size_bytes <= 10_000 and ring.evicted_for_space > 0


def _record(now: float, state: State, events: tuple[Event, ...] = ()) -> TickRecord:
    sample = EvidenceSample(evidence_t=now)
    result = StepResult(state=state, command=MotionCommand(CommandAction.ESTOP), events=events)
    from supervisor.actuation.feedback import DriveFeedback

    feedback = DriveFeedback(odometry=None, faults=frozenset(), reset_requested=False)
    return TickRecord(int(now * 50), now, sample, feedback, TickInputs(evidence_t=now), result)


def _estop(now: float) -> Event:
    return Event(now, "transition", {"from": "idle", "to": "estop", "cause": "estop_gesture"})


def _run_ticks(recorder: IncidentRecorder, start: float, end: float, events_at: dict[float, Event]) -> None:
    t = start
    while t <= end + 1e-9:
        event = next((e for at, e in events_at.items() if abs(at - t) < 1e-6), None)
        recorder.offer([_state_item(t)])
        recorder.on_tick(_record(t, State.ESTOP, (event,) if event else ()))
        t = round(t + 0.02, 6)


def test_an_unwritable_directory_loses_the_recording_counted_never_the_loop(tmp_path: Path) -> None:
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("a file where the directory should be")
    recorder = IncidentRecorder(RecorderConfig(buffer_s=1.0, after_s=0.2), blocker / "incidents").start()
    _run_ticks(recorder, 0.0, 2.0, {1.0: _estop(1.0)})  # the loop goes on through the failure
    recorder.close()
    assert recorder.counters["failed"] == 1 and recorder.counters["recordings"] == 0
    assert "not-a-dir" in (recorder.last_error or "")


def test_a_busy_writer_drops_incidents_counted(tmp_path: Path) -> None:
    recorder = IncidentRecorder(RecorderConfig(buffer_s=1.0, after_s=0.0), tmp_path)  # writer not started
    for i in range(QUEUE_SIZE + 2):
        recorder.request(f"test {i}")
        recorder.on_tick(_record(float(i), State.IDLE))
    assert recorder.counters["dropped"] == 2


def test_a_flapping_fault_opens_one_incident_per_buffer(tmp_path: Path) -> None:
    recorder = IncidentRecorder(RecorderConfig(buffer_s=5.0, after_s=0.1), tmp_path).start()
    flaps = {round(0.5 * i, 6): Event(0.5 * i, "fault", {"cause": "stale_evidence"}) for i in range(1, 12)}
    _run_ticks(recorder, 0.0, 6.0, flaps)
    recorder.close()
    assert recorder.counters["recordings"] == 2  # at 0.5 s and at 5.5 s
    assert recorder.counters["suppressed"] == 9


def test_the_estop_recording_holds_the_seconds_before_and_after(tmp_path: Path) -> None:
    recorder = IncidentRecorder(RecorderConfig(buffer_s=2.0, after_s=0.5), tmp_path).start()
    _run_ticks(recorder, 0.0, 6.0, {4.0: _estop(4.0)})
    recorder.close()
    [path] = recorder.written
    with open(path, "rb") as handle:
        times = [m.log_time / 1e9 for _s, _c, m in make_reader(handle).iter_messages(topics=[topics.STATE])]
    assert times[0] == pytest.approx(2.0) and times[-1] == pytest.approx(4.5)


def test_prune_keeps_the_count_size_and_age_bounds(tmp_path: Path) -> None:
    for i in range(6):
        path = tmp_path / f"incident-2026120{i}T000000.000Z-estop-x.mcap"
        path.write_bytes(b"x" * 1024 * 400)
        os.utime(path, (time.time() - (6 - i) * 86400, time.time() - (6 - i) * 86400))
    kept_newest = recordings(tmp_path)[-1]
    cfg = RecorderConfig(max_recordings=4, max_age_days=4.5, max_total_mb=1.0)
    removed = prune(tmp_path, cfg, keep=kept_newest)
    left = recordings(tmp_path)
    # age removes the two oldest (6 and 5 days), size (1 MiB) another: two of 400 KiB remain
    assert len(removed) == 4 and left[-1] == kept_newest and len(left) == 2


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 256 KiB tmpfs of our own (needs root and mount), so "the disk is full" is the kernel's."""
    mount_point = tmp_path / "disk"
    mount_point.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a small tmpfs needs root")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount_point)],
                          capture_output=True, text=True, check=False)  # fmt: skip
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield mount_point
    finally:
        subprocess.run(["umount", str(mount_point)], check=False)


def test_a_full_disk_loses_the_recording_counted_and_the_next_one_is_written(
    small_disk: Path, caplog: pytest.LogCaptureFixture
) -> None:
    filler = small_disk / "filler"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT)
    with contextlib.suppress(OSError):  # fill the disk to the last block (ENOSPC ends it)
        while True:
            os.write(fd, b"\0" * 4096)
    os.close(fd)
    recorder = IncidentRecorder(RecorderConfig(buffer_s=1.0, after_s=0.2), small_disk / "incidents").start()
    ticks_before = time.monotonic()
    _run_ticks(recorder, 0.0, 2.0, {1.0: _estop(1.0)})
    deadline = time.monotonic() + 10.0
    while recorder.counters["failed"] == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert recorder.counters["failed"] == 1 and recorder.counters["recordings"] == 0
    assert "the disk is full" in (recorder.last_error or "")
    assert list((small_disk / "incidents").glob("*.partial")) == []  # no torn file left behind
    filler.unlink()  # space again: the recorder goes on with the next incident
    _run_ticks(recorder, 3.0, 5.0, {4.0: _estop(4.0)})
    recorder.close()
    assert recorder.counters["recordings"] == 1 and len(recordings(small_disk / "incidents")) == 1
    assert time.monotonic() - ticks_before < 30.0
    # the SDK's one warning per message it could not write is limited (a burst, not one per message)
    sdk_lines = [r for r in caplog.records if r.name.startswith("foxglove")]
    assert 0 < len(sdk_lines) <= 5, len(sdk_lines)
