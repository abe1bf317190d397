"""The real daemon's incident recorder and live view: ``record`` over the socket writes an MCAP
file, a Foxglove WebSocket client receives the live channels, and the README's walk (the shipped
video, the simulated drives) drives the base, e-stops on the open palm and leaves a recording
of it with the camera frames in it."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from harness import REPO, Daemon, wait_for
from mcap.reader import make_reader
from recording.ws_client import FoxgloveClient  # tests/recording (tests/ is on the path)

from supervisor.daemon.control_socket import request
from supervisor.recording import topics
from supervisor.recording.store import jpeg_of, recordings, summarize

WALK_VIDEO = REPO / "docs" / "walk" / "walk.mp4"


@pytest.fixture
def daemons() -> Iterator[list[Daemon]]:
    started: list[Daemon] = []
    yield started
    for daemon in started:
        daemon.stop()


def _live_port(daemon: Daemon) -> int:
    status = daemon.wait_status(lambda s: s["recording"]["live_view"]["url"], "the live view's address")
    return int(status["recording"]["live_view"]["url"].rsplit(":", 1)[1])


def _receive(port: int, wanted: set[str], timeout_s: float = 30.0) -> dict[str, list[bytes]]:
    client = FoxgloveClient("127.0.0.1", port)
    try:
        channels = client.channels_until(wanted, timeout_s)
        assert wanted <= set(channels), f"advertised: {sorted(channels)}"
        subscriptions = client.subscribe([channels[topic] for topic in sorted(wanted)])
        return client.messages(subscriptions, wanted, timeout_s)
    finally:
        client.close()


def test_record_over_the_socket_and_the_live_view(daemons: list[Daemon], tmp_path: Path) -> None:
    daemon = Daemon(tmp_path / "d", live_view={"enabled": True, "port": 0})
    daemons.append(daemon)
    daemon.start()
    got = _receive(_live_port(daemon), {topics.STATE, topics.CAN, topics.EVIDENCE})
    state = json.loads(got[topics.STATE][-1])
    assert state["state"] == "estop" and "startup" in state["causes"]
    assert json.loads(got[topics.CAN][0])["direction"] in ("rx", "tx")

    reply = request(daemon.socket, {"cmd": "record"}, timeout_s=5.0)
    assert reply["ok"], reply

    def requested() -> Path | None:
        return next((p for p in recordings(daemon.incidents_dir) if "-request-" in p.name), None)

    path = wait_for(requested, 30.0, "the requested recording")
    summary = summarize(path)
    assert summary.incident["trigger"] == "request" and summary.channels[topics.STATE] > 10
    status = daemon.status()
    assert status["recording"]["recorder"]["recordings"] >= 1


@pytest.mark.models
@pytest.mark.slow
def test_the_walk_moves_the_base_and_its_open_palm_leaves_a_recording_with_frames(
    daemons: list[Daemon], tmp_path: Path, hand_model_path: Path, pose_model_path: Path
) -> None:
    env = {
        "GESTURE_SUPERVISOR_HAND_MODEL": str(hand_model_path),
        "GESTURE_SUPERVISOR_POSE_MODEL": str(pose_model_path),
    }
    # the walk's commands with the README's flags; evidence may be 1 s old instead of 0.5 s (the
    # most the safety design allows), since the test machine is shared and may be slow
    daemon = Daemon(tmp_path / "d", live_view={"enabled": True, "port": 0},
                    control={"hand_lost_timeout_s": 0.6, "evidence_stale_timeout_s": 1.0})  # fmt: skip
    daemons.append(daemon)
    daemon.start("--simulated-drives", "--linger", source=f"video:{WALK_VIDEO}", env=env)
    got = _receive(_live_port(daemon), {topics.IMAGE, topics.STATE}, timeout_s=60.0)
    assert jpeg_of(got[topics.IMAGE][0])[:2] == b"\xff\xd8"  # camera frames reach a live client (JPEG)

    def operator_until_it_moves() -> dict[str, Any] | None:
        # as the walk's operator does: reset while latched (at start, and again should a slow,
        # shared machine let the evidence go stale), until the pointing hand drives the base
        status = daemon.status_or_none()
        if status is None:
            return None
        if float((status.get("pose") or {}).get("x_m", 0.0)) > 0.2:
            return status
        if status["state"] == "estop" and "estop_gesture" not in status["causes"]:
            request(daemon.socket, {"cmd": "reset"}, timeout_s=5.0)
        return None

    try:
        status = wait_for(operator_until_it_moves, 120.0, "the base driving forward on the pointing hand",
                          poll=0.5)  # fmt: skip
    except AssertionError as exc:  # say why: the daemon's own account of what happened
        story = [line for line in daemon.log_text().splitlines()
                 if any(word in line for word in ("transition", "fault", "ignored", "rates"))]
        raise AssertionError(f"{exc}\n" + "\n".join(story[:80])) from None
    assert status["simulated_drives"] is True
    daemon.wait_status(lambda s: "estop_gesture" in s["causes"], "the open palm's e-stop", timeout=60)

    def estop_recording() -> Path | None:
        return next((p for p in recordings(daemon.incidents_dir) if "estop_gesture" in p.name), None)

    path = wait_for(estop_recording, 30.0, "the e-stop's recording")
    summary = summarize(path)
    assert summary.channels.get(topics.IMAGE, 0) >= 5, summary.channels
    with open(path, "rb") as handle:
        reader = make_reader(handle)
        hands = [json.loads(m.data) for _s, _c, m in reader.iter_messages(topics=[topics.LANDMARKS])]
    assert any(h["gesture"] == "open_palm" for frame in hands for h in frame["hands"])
