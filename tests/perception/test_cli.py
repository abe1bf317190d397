"""``detect``, ``replay`` and ``models`` as real subprocesses: output contract and bad input."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path

import cv2
import pytest

from perception.helpers import assert_clean_failure, first_image, no_hand_image, run_cli

# The contract's fields, plus "look" (added by the second look: "first" or "second").
HAND_FIELDS = {"gesture", "confidence", "direction", "angle_deg", "handedness", "score", "bbox", "look"}
PERSON_FIELDS = {"distance_m", "uncertainty_m", "zone", "score", "bbox"}


@pytest.mark.models
def test_detect_json_on_images(model_env: dict[str, str], data_dir: Path) -> None:
    pointing = first_image(data_dir, "pointing")
    empty = no_hand_image(data_dir)
    proc = run_cli(["detect", "--json", str(pointing), str(empty)], env=model_env)
    assert proc.returncode == 0, proc.stderr
    records = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [r["file"] for r in records] == [str(pointing), str(empty)]
    hand = records[0]["hands"][0]
    assert set(hand) == HAND_FIELDS
    assert hand["look"] in {"first", "second"}
    assert hand["gesture"] in {"pointing", "open_palm", "fist", "thumbs_up", "peace", "unknown"}
    assert len(hand["bbox"]) == 4 and 0.0 <= hand["confidence"] <= 1.0
    assert records[1]["hands"] == []
    for person in records[0]["persons"]:
        assert set(person) == PERSON_FIELDS


@pytest.mark.models
def test_detect_json_on_a_video_has_frame_and_time(
    model_env: dict[str, str], data_dir: Path, make_video: Callable[..., Path]
) -> None:
    video = make_video([(first_image(data_dir, "fist"), 3)], fps=10.0)
    proc = run_cli(["detect", "--json", "--no-pose", str(video)], env=model_env)
    assert proc.returncode == 0, proc.stderr
    records = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [(r["frame"], r["t"]) for r in records] == [(0, 0.0), (1, 0.1), (2, 0.2)]
    assert all(r["persons"] == [] and len(r["hands"]) >= 1 for r in records)


@pytest.mark.models
def test_detect_bad_files_give_clear_errors_and_exit_2(model_env: dict[str, str], tmp_path: Path) -> None:
    corrupt = tmp_path / "corrupt.jpg"
    corrupt.write_bytes(b"\xff\xd8\xff\xe0 truncated jpeg")
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    proc = run_cli(["detect", "--json", str(corrupt), str(empty), "camera:9"], env=model_env)
    assert_clean_failure(
        proc, 2, "corrupt.jpg: cannot be decoded", "empty.mp4: cannot be opened", "camera 9: cannot open"
    )
    errors = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [e["file"] for e in errors] == [str(corrupt), str(empty), "camera:9"]
    assert all("error" in e for e in errors)


@pytest.mark.models
def test_detect_with_a_wrong_model_file(model_env: dict[str, str], data_dir: Path, tmp_path: Path) -> None:
    wrong = tmp_path / "hand.task"
    wrong.write_bytes(b"PK\x03\x04 not really a bundle")
    env = {**model_env, "GESTURE_SUPERVISOR_HAND_MODEL": str(wrong)}
    proc = run_cli(["detect", str(first_image(data_dir, "fist"))], env=env)
    assert_clean_failure(proc, 2, f"{wrong}: MediaPipe cannot load it")


def test_detect_without_models_says_how_to_get_them(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("GESTURE_SUPERVISOR_")}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    proc = run_cli(["detect", str(tmp_path / "x.jpg")], env=env)
    assert_clean_failure(proc, 2, "gesture-supervisor models fetch", "GESTURE_SUPERVISOR_HAND_MODEL")


def test_models_fetch_offline_fails_clearly(tmp_path: Path) -> None:
    proc = run_cli(
        ["models", "fetch", "--cache-dir", str(tmp_path / "c"), "--mirror", "http://127.0.0.1:9",
         "--timeout", "3"]
    )
    assert_clean_failure(proc, 1, "download of hand from http://127.0.0.1:9/", "failed")
    assert not (tmp_path / "c" / "hand_landmarker.task").exists()


def test_models_verify_reports_a_hash_mismatch(tmp_path: Path, hand_model_path: Path) -> None:
    cache = tmp_path / "cache"
    cache.mkdir()
    (cache / "hand_landmarker.task").write_bytes(hand_model_path.read_bytes()[:-10])  # truncated copy
    env = {k: v for k, v in os.environ.items() if not k.startswith("GESTURE_SUPERVISOR_")}
    proc = run_cli(["models", "verify", "--cache-dir", str(cache), "--json"], env=env)
    assert proc.returncode == 1
    lines = {r["kind"]: r for r in map(json.loads, proc.stdout.splitlines())}
    assert "SHA-256 mismatch" in lines["hand"]["error"]
    assert "models fetch" in lines["pose"]["error"]


@pytest.mark.models
def test_replay_writes_events_and_an_annotated_video(
    model_env: dict[str, str], data_dir: Path, make_video: Callable[..., Path], tmp_path: Path
) -> None:
    video = make_video([(first_image(data_dir, "open_palm"), 12), (no_hand_image(data_dir), 4)])
    events, annotated = tmp_path / "events.jsonl", tmp_path / "out.mp4"
    proc = run_cli(
        ["replay", str(video), "--events", str(events), "--annotate", str(annotated)], env=model_env
    )
    assert proc.returncode == 0, proc.stderr
    assert "100% frame 16/16" in proc.stderr  # the progress bar
    records = [json.loads(line) for line in events.read_text().splitlines()]
    assert records[-1]["kind"] == "summary" and records[-1]["frames"] == 16
    # The open palm is an e-stop within 150 ms of its first frame, through the whole pipeline.
    estop = next(r for r in records if r.get("cause") == "estop_gesture")
    assert estop["t"] <= 0.150
    assert records[-1]["final_state"] == "estop"
    capture = cv2.VideoCapture(str(annotated))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 16
    capture.release()
    # and one line for people on stdout, since the events went to the file
    assert proc.stdout.startswith("replay: 16 frames, ") and "final state estop (estop_gesture" in proc.stdout


@pytest.mark.models
def test_replay_of_an_empty_video_is_a_clear_error(model_env: dict[str, str], tmp_path: Path) -> None:
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    assert_clean_failure(run_cli(["replay", str(empty)], env=model_env), 2, "empty.mp4: cannot be opened")


@pytest.mark.models
def test_detect_on_an_empty_folder_or_a_fifo_says_what_it_is_and_exits_2(
    model_env: dict[str, str], tmp_path: Path
) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    fifo = tmp_path / "camera.png"
    os.mkfifo(fifo)

    proc = run_cli(["detect", str(empty), str(fifo)], env=model_env)

    assert_clean_failure(proc, 2, "empty: no images in it", "camera.png: is a FIFO (named pipe), not a file")
