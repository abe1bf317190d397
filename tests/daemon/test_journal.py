"""The event journal: append-only JSON lines, rotation, failure reporting and recovery, reading."""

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

from supervisor.config.daemon import JournalConfig
from supervisor.daemon.journal import EventJournal
from supervisor.files.journal import (
    JOURNAL_FILE,
    journal_files,
    last_recorded_state,
    matches,
    parse_ts,
    read_journal,
)


def _journal(directory: Path, **overrides: object) -> EventJournal:
    cfg = JournalConfig.model_validate({"dir": str(directory), "flush_interval_s": 0.05, **overrides})
    journal = EventJournal(cfg)
    journal.start()
    return journal


def _wait(predicate: object, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():  # type: ignore[operator]
            return True
        time.sleep(0.02)
    return False


def test_records_are_appended_in_order_and_survive_a_restart(tmp_path: Path) -> None:
    journal = _journal(tmp_path)
    journal.record("start", state="estop", cause="startup")
    journal.record("transition", t=1.25, **{"from": "estop", "to": "idle", "cause": "reset"})
    journal.close()
    second = _journal(tmp_path)  # a new run appends, never truncates
    second.record("stop", state="idle", cause="sigterm")
    second.close()

    records = list(read_journal(tmp_path))

    assert [r["kind"] for r in records] == ["start", "transition", "stop"]
    assert records[1]["t"] == 1.25 and records[1]["to"] == "idle"
    assert all(isinstance(parse_ts(str(r["ts"])), float) for r in records)


def test_records_reach_the_disk_within_the_flush_interval_without_close(tmp_path: Path) -> None:
    journal = _journal(tmp_path, flush_interval_s=0.1)
    journal.record("fault", fault="bus_error")
    try:
        assert _wait(
            lambda: (
                (tmp_path / JOURNAL_FILE).exists() and "bus_error" in (tmp_path / JOURNAL_FILE).read_text()
            )
        )
    finally:
        journal.close()


def test_flush_returns_once_everything_queued_before_it_is_on_disk(tmp_path: Path) -> None:
    journal = _journal(tmp_path, flush_interval_s=5.0)  # the interval alone would take 5 s
    try:
        for index in range(50):
            journal.record("command", index=index)
        started = time.monotonic()
        flushed = journal.flush()
        took = time.monotonic() - started
        records = list(read_journal(tmp_path))
    finally:
        journal.close()

    assert flushed and took < 4.0
    assert [r["index"] for r in records] == list(range(50))
    assert journal.flush() is False  # closed: no writer to wait for


def test_rotation_keeps_at_most_rotate_count_files_and_reads_oldest_first(tmp_path: Path) -> None:
    journal = _journal(tmp_path, max_bytes=4096, rotate_count=2)
    for index in range(400):  # ~60 bytes each: several rotations
        journal.record("command", index=index, action="stop")
    journal.close()

    files = journal_files(tmp_path)
    indices = [int(str(r["index"])) for r in read_journal(tmp_path)]

    assert [f.name for f in files] == [f"{JOURNAL_FILE}.2", f"{JOURNAL_FILE}.1", JOURNAL_FILE]
    assert all(f.stat().st_size <= 4096 for f in files)
    assert indices == sorted(indices) and indices[-1] == 399  # oldest dropped, order kept
    assert len(indices) < 400


def test_an_unwritable_journal_is_reported_counted_and_recovers(tmp_path: Path) -> None:
    # /dev/full fails every write with ENOSPC: a full disk, without needing one
    os.symlink("/dev/full", tmp_path / JOURNAL_FILE)
    journal = _journal(tmp_path)
    try:
        journal.record("transition", to="estop", cause="bus_error")
        assert _wait(lambda: not journal.healthy)
        health = journal.health()
        assert health.errors >= 1 and health.lost >= 1
        assert "No space left" in str(health.last_error)

        (tmp_path / JOURNAL_FILE).unlink()  # the operator frees the disk
        assert _wait(lambda: journal.record("fault", fault="x") or journal.healthy, timeout_s=8.0)
    finally:
        journal.close()
    kinds = [r["kind"] for r in read_journal(tmp_path)]
    assert kinds[0] == "journal_recovered"


def test_a_journal_directory_that_cannot_be_created_is_reported_not_raised(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    journal = _journal(blocker / "journal")
    try:
        journal.record("start")
        assert not journal.healthy
        assert "cannot open" in str(journal.health().last_error)
    finally:
        journal.close()


def test_a_torn_last_line_is_skipped_when_reading(tmp_path: Path) -> None:
    lines = [
        json.dumps({"ts": "2026-01-01T00:00:00.000Z", "kind": "transition", "to": "idle"}),
        '{"ts": "2026-01-01T00:0',
    ]
    (tmp_path / JOURNAL_FILE).write_text("\n".join(lines))

    assert [r["to"] for r in read_journal(tmp_path)] == ["idle"]


def test_last_recorded_state_is_the_newest_transition_or_stop(tmp_path: Path) -> None:
    rows = [
        {"ts": "2026-01-01T00:00:00.000Z", "kind": "transition", "to": "executing", "cause": "hold_elapsed"},
        {"ts": "2026-01-01T00:00:01.000Z", "kind": "command", "action": "navigate"},
    ]
    (tmp_path / f"{JOURNAL_FILE}.1").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    (tmp_path / JOURNAL_FILE).write_text(json.dumps({"kind": "command", "action": "stop"}) + "\n")

    assert last_recorded_state(tmp_path) == {
        "state": "executing",
        "cause": "hold_elapsed",
        "ts": rows[0]["ts"],
    }
    assert last_recorded_state(tmp_path / "missing") is None


def test_filters_by_kind_and_since() -> None:
    entry: dict[str, object] = {"ts": "2026-05-01T12:00:00.000Z", "kind": "reset"}

    assert matches(entry, None, frozenset({"reset"}))
    assert not matches(entry, None, frozenset({"fault"}))
    assert matches(entry, parse_ts("2026-05-01T11:59:59Z"), None)
    assert not matches(entry, parse_ts("2026-05-01T12:00:01Z"), None)


# --- hostile disks (issue 10, items 4 and 5) ---------------------------------------------------
@pytest.fixture
def tiny_disk(tmp_path: Path) -> Iterator[Path]:
    """A real 64 KiB tmpfs: a disk that fills up, without filling the machine's."""
    mount = tmp_path / "disk"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)],
                          capture_output=True, text=True, check=False)  # fmt: skip
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs (needs root): {done.stderr.strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True, check=False)


def _fill(directory: Path) -> Path:
    filler = directory / "filler"
    with open(filler, "wb", buffering=0) as handle, contextlib.suppress(OSError):  # ENOSPC: full
        for _ in range(1000):
            handle.write(b"x" * 1024)
    return filler


def test_a_full_disk_is_counted_never_ends_the_writer_leaves_no_torn_line_and_recovers(
    tiny_disk: Path,
) -> None:
    journal = _journal(tiny_disk / "journal")
    try:
        journal.record("start")
        assert _wait(lambda: journal.health().written == 1)
        filler = _fill(tiny_disk)
        for index in range(200):  # far more than the last page holds
            journal.record("fault", fault="bus_error", index=index, pad="p" * 100)
        assert _wait(lambda: not journal.healthy and journal.health().lost > 0)
        lost_while_full = journal.health().lost

        filler.unlink()  # the operator frees the disk
        assert _wait(lambda: journal.healthy, timeout_s=8.0)
        journal.record("transition", to="idle", cause="reset")
        assert _wait(lambda: journal.health().written >= 2)
    finally:
        journal.close()

    lines = (tiny_disk / "journal" / JOURNAL_FILE).read_bytes().splitlines()
    records = [json.loads(line) for line in lines]  # every line whole: none torn
    recovered = [r for r in records if r["kind"] == "journal_recovered"]
    assert lost_while_full >= 1 and journal.health().errors >= 1
    assert len(recovered) == 1 and int(recovered[0]["lost"]) >= 1
    assert records[-1]["kind"] == "transition"  # written after the disk had room again


def test_a_deleted_journal_directory_is_detected_recreated_and_the_gap_counted(tmp_path: Path) -> None:
    directory = tmp_path / "journal"
    journal = _journal(directory)
    try:
        journal.record("start")
        assert _wait(lambda: journal.health().written == 1 and (directory / JOURNAL_FILE).exists())
        time.sleep(0.1)  # past one fsync
        shutil.rmtree(directory)  # an admin cleaning up /var/lib
        journal.record("fault", fault="bus_error")
        journal.record("transition", to="estop", cause="bus_error")
        assert _wait((directory / JOURNAL_FILE).exists, timeout_s=5.0)
        journal.record("transition", to="idle", cause="reset")
        assert _wait(lambda: any(r["kind"] == "transition" and r["to"] == "idle"
                                 for r in read_journal(directory)))  # fmt: skip
        health = journal.health()
    finally:
        journal.close()

    records = list(read_journal(directory))
    after_deletion = [r for r in records if r["kind"] in ("fault", "transition") and r.get("to") != "idle"]
    assert records[0]["kind"] == "journal_recovered" and records[0]["lost"] >= 1
    assert "deleted or replaced" in str(records[0]["after"])
    assert health.lost == records[0]["lost"] and health.errors >= 1 and health.healthy
    assert health.lost + len(after_deletion) == 2  # every record after the deletion: kept or counted
