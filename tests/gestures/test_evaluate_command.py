"""``gesture-supervisor evaluate`` as users run it: a real subprocess, real models, real photos."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

CLI = [sys.executable, "-m", "supervisor"]


def _run(*args: str | Path, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, "evaluate", *map(str, args)], capture_output=True, text=True,
                          timeout=600, check=False, env={**os.environ, **(env or {})})


def test_missing_manifest_is_a_clear_error(tmp_path: Path) -> None:
    proc = _run(tmp_path / "nowhere.csv")
    assert proc.returncode == 2
    assert "nowhere.csv: not found" in proc.stderr and "Traceback" not in proc.stderr


def test_bad_direction_names_file_and_line(tmp_path: Path) -> None:
    (tmp_path / "a.jpg").write_bytes(b"")
    (tmp_path / "MANIFEST.csv").write_text("file,label,direction\na.jpg,pointing,upwards\n")
    proc = _run(tmp_path / "MANIFEST.csv")
    assert proc.returncode == 2
    assert f"{tmp_path / 'MANIFEST.csv'}:2: direction: unknown direction 'upwards'" in proc.stderr


def test_missing_photo_names_file_and_line(tmp_path: Path) -> None:
    (tmp_path / "MANIFEST.csv").write_text("file,label\nmissing.jpg,fist\n")
    proc = _run(tmp_path / "MANIFEST.csv")
    assert proc.returncode == 2
    assert ":2: file:" in proc.stderr and "missing.jpg not found" in proc.stderr


@pytest.mark.models
@pytest.mark.data
def test_json_plot_and_cache_on_a_small_subset(
    data_extra_dir: Path, hand_model_path: Path, pose_model_path: Path, tmp_path: Path
) -> None:
    # Two photos per label from two sources (links to the real photos, nothing copied).
    with (data_extra_dir / "MANIFEST.csv").open(newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    chosen: dict[tuple[str, str], list[dict[str, str]]] = {}
    for row in rows:
        if row["source_repo"].startswith(("sumitrathor1", "Mariia00")):
            group = chosen.setdefault((row["label"], row["source_repo"]), [])
            if len(group) < 1:
                group.append(row)
    subset = [r for group in chosen.values() for r in group]
    for row in subset:
        link = tmp_path / row["file"]
        link.parent.mkdir(parents=True, exist_ok=True)
        link.symlink_to(data_extra_dir / row["file"])
    manifest = tmp_path / "MANIFEST.csv"
    with manifest.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=["file", "label", "direction", "source_repo", "notes"],
                                extrasaction="ignore")
        writer.writeheader()
        writer.writerows(subset)
    env = {"GESTURE_SUPERVISOR_HAND_MODEL": str(hand_model_path),
           "GESTURE_SUPERVISOR_POSE_MODEL": str(pose_model_path)}
    plot = tmp_path / "confusion.png"
    # the photos are symlinks to the shared data set, outside the manifest's folder
    args = (manifest, "--json", "--cache", tmp_path / "cache", "--rotate-pointing", "--loso", "--plot", plot,
            "--allow-outside")
    proc = _run(*args, env=env)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    overall = report["overall"]
    assert overall["photos"] == len(subset)
    for rate in ("missed_stop", "false_motion", "false_stop", "recall", "confusion"):
        assert rate in overall
    assert set(report["per_source"]) == {r["source_repo"] for r in subset}
    assert sum(sum(row.values()) for row in overall["confusion"].values()) == len(subset)
    pointing = sum(r["label"] == "pointing" for r in subset)
    assert report["rotated_pointing"]["photos"] == 8 * pointing
    assert set(report["loso"]["chosen_borders"]) == set(report["per_source"])
    assert report["second_look"]["command_photos"] == sum(r["label"] != "negative" for r in subset)
    assert report["zoom_out"]["command_photos"] == report["second_look"]["command_photos"]
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "photos" in proc.stderr  # progress on stderr, never on stdout
    # The cache gives the same answer the second time, without MediaPipe.
    again = _run(*args, env=env)
    assert json.loads(again.stdout) == report
    # The human-readable form names the three rates.
    text = _run(manifest, "--cache", tmp_path / "cache", "--allow-outside", env=env)
    assert text.returncode == 0
    for phrase in ("missed stop/detected", "false motion", "false stop", "per-class recall", "second look",
                   "zoom-out look"):
        assert phrase in text.stdout


#: A handful of upper-body webcam photos (one man, one woman) that read right at 3 m.
DISTANCE_PHOTOS = (
    ("data", "gestures/open_palm/linto__hello__hello.02456470-1ae0-11ec-b478-84ef18797359.jpg"),
    ("data", "gestures/open_palm/linto__hello__hello.217f0c74-1ae0-11ec-b478-84ef18797359.jpg"),
    ("data", "gestures/negative/linto__callme__callme.684da920-1ae1-11ec-b478-84ef18797359.jpg"),
    ("extra", "gestures/pointing/mari__D__0.jpg"),
)


@pytest.mark.models
@pytest.mark.data
def test_distance_table_shows_the_hand_at_the_camera_models_size_and_reads_it_at_3_m(
    data_dir: Path, data_extra_dir: Path, hand_model_path: Path, pose_model_path: Path, tmp_path: Path
) -> None:
    rows = []
    for which, file in DISTANCE_PHOTOS:
        folder = data_dir if which == "data" else data_extra_dir
        with (folder / "MANIFEST.csv").open(newline="", encoding="utf-8-sig") as handle:
            rows += [r for r in csv.DictReader(handle) if r["file"] == file]
        link = tmp_path / file
        link.parent.mkdir(parents=True, exist_ok=True)
        link.symlink_to(folder / file)
    assert len(rows) == len(DISTANCE_PHOTOS)
    manifest = tmp_path / "MANIFEST.csv"
    with manifest.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=["file", "label", "direction", "source_repo"],
                                extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    env = {"GESTURE_SUPERVISOR_HAND_MODEL": str(hand_model_path),
           "GESTURE_SUPERVISOR_POSE_MODEL": str(pose_model_path)}
    proc = _run(manifest, "--json", "--distance", "3", "--allow-outside", env=env)
    assert proc.returncode == 0, proc.stderr
    (at_3,) = json.loads(proc.stdout)["distance"]
    assert at_3["distance_m"] == 3.0 and at_3["photos"] == len(DISTANCE_PHOTOS)
    # the default camera (1280x720, 60°) makes a 0.095 m palm 35 px long at 3 m, and the frames
    # built show the hands the pipeline finds at that size
    assert at_3["palm_px"] == pytest.approx(35.1, abs=0.1)
    assert at_3["palm_px_found_median"] == pytest.approx(35.1, rel=0.3)
    assert at_3["missed_stop"]["count"] == 0 and at_3["missed_stop"]["stop_photos"] == 2
    assert at_3["false_motion"]["count"] == 0
    assert at_3["recall"]["pointing"]["right"] == 1
    # a 35 px hand is found by the pose-guided second look, which is what makes the far operator work
    assert at_3["found_by_look"]["second"] >= 1

    bad = _run(manifest, "--distance", "0.1", "--allow-outside", env=env)
    assert bad.returncode == 2 and "outside 0.3-20 m" in bad.stderr
