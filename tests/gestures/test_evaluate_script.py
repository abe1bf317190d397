"""``scripts/evaluate_gestures.py`` as users run it: a real subprocess, real model, real photos."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "evaluate_gestures.py"


def _run(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(SCRIPT), *map(str, args)],
        capture_output=True, text=True, timeout=300, check=False,
    )


def test_missing_data_folder_is_a_clear_error(tmp_path: Path) -> None:
    proc = _run("--data", tmp_path / "nowhere", "--hand-model", tmp_path / "x.task")
    assert proc.returncode == 2
    assert "MANIFEST.csv: not found" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_bad_manifest_label_names_file_and_line(tmp_path: Path) -> None:
    (tmp_path / "MANIFEST.csv").write_text("file,label,direction\ngestures/a.jpg,wave,\n")
    proc = _run("--data", tmp_path, "--hand-model", tmp_path / "x.task")
    assert proc.returncode == 2
    assert f"{tmp_path / 'MANIFEST.csv'}:2: label: unknown label 'wave'" in proc.stderr


@pytest.mark.data
def test_missing_model_is_a_clear_error(data_dir: Path, tmp_path: Path) -> None:
    proc = _run("--data", data_dir, "--hand-model", tmp_path / "missing.task")
    assert proc.returncode == 2
    assert "hand model not found" in proc.stderr and "GESTURE_SUPERVISOR_HAND_MODEL" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.data
def test_wrong_model_file_is_a_clear_error(data_dir: Path, tmp_path: Path) -> None:
    bogus = tmp_path / "bogus.task"
    bogus.write_bytes(b"not a model")
    proc = _run("--data", data_dir, "--hand-model", bogus, "--no-rotation")
    assert proc.returncode == 2
    assert str(bogus) in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.models
@pytest.mark.data
def test_json_report_on_a_small_subset(data_dir: Path, hand_model_path: Path, tmp_path: Path) -> None:
    # A 2-image-per-label subset (links to the real photos, nothing copied) keeps this quick.
    with (data_dir / "MANIFEST.csv").open(newline="", encoding="utf-8") as handle:
        rows = [r for r in csv.DictReader(handle) if r["file"].startswith("gestures/")]
    chosen: dict[str, list[dict[str, str]]] = {}
    for row in rows:
        chosen.setdefault(row["label"], [])
        if len(chosen[row["label"]]) < 2:
            chosen[row["label"]].append(row)
    subset = [r for group in chosen.values() for r in group]
    for row in subset:
        link = tmp_path / row["file"]
        link.parent.mkdir(parents=True, exist_ok=True)
        link.symlink_to(data_dir / row["file"])
    with (tmp_path / "MANIFEST.csv").open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(subset[0]))
        writer.writeheader()
        writer.writerows(subset)

    proc = _run("--data", tmp_path, "--hand-model", hand_model_path, "--json", "--cache", tmp_path / "c")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    dev = report["dev"]
    assert dev["images"] == len(subset) == 12
    assert sum(sum(row.values()) for row in dev["confusion"].values()) == 12
    rotation = report["rotation"]
    assert rotation["images"] == 2 * 8
    assert set(rotation["per_rotation"]) == {str(a) for a in range(0, 360, 45)}
    # The cache gives the same answer the second time.
    again = _run("--data", tmp_path, "--hand-model", hand_model_path, "--json", "--cache", tmp_path / "c")
    assert json.loads(again.stdout) == report
