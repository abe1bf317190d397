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
