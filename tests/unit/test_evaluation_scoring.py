"""The evaluation's arithmetic on hand-made outcomes: the three rates, severity order, manifests, cache."""

from __future__ import annotations

from pathlib import Path

import pytest

from supervisor.errors import ManifestError
from supervisor.evaluation.manifest import load_manifest
from supervisor.evaluation.scoring import Outcome, Sample, rates, report
from supervisor.evaluation.sighting_cache import SightingCache
from supervisor.vocabulary import Direction


def _o(label: str, predicted: str, source: str = "a", **kw: object) -> Outcome:
    return Outcome(Sample(f"{label}-{predicted}.jpg", label, source), predicted, **kw)  # type: ignore[arg-type]


def test_the_three_rates_are_counted_separately() -> None:
    r = rates([
        _o("open_palm", "open_palm"), _o("open_palm", "unknown"), _o("open_palm", "no_hand"),
        _o("negative", "fist"), _o("negative", "open_palm"),
        _o("negative", "unknown"), _o("negative", "no_hand"),
        _o("peace", "pointing"), _o("fist", "fist"),
    ])
    assert (r.stop_photos, r.stop_detected, r.missed_stop, r.missed_stop_detected) == (3, 2, 2, 1)
    assert r.missed_stop_of_detected == 0.5 and r.missed_stop_of_all == pytest.approx(2 / 3)
    assert (r.negatives, r.false_motion, r.false_stop) == (4, 1, 1)
    assert r.motion_confusions == 1  # peace read as pointing moves the robot
    assert r.correct == 1 + 2 + 1 and r.accuracy == pytest.approx(4 / 9)
    assert r.recall["negative"] == (2, 4)


def test_worst_files_come_in_the_policy_order_and_sources_apart() -> None:
    rep = report([_o("negative", "open_palm", "b"), _o("negative", "pointing", "a"),
                  _o("open_palm", "no_hand", "b"), _o("peace", "unknown", "a")])
    assert [o.sample.label + ">" + o.predicted for o in rep.errors] == [
        "open_palm>no_hand", "negative>pointing", "negative>open_palm", "peace>unknown"]
    assert set(rep.per_source) == {"a", "b"} and rep.per_source["b"].false_stop == 1


def test_rotated_pointing_expects_the_rotated_sector() -> None:
    sample = Sample("p.jpg", "pointing", "a", Direction.NE)
    right = Outcome(sample, "pointing", Direction.N, rotation_deg=45)
    wrong = Outcome(sample, "pointing", Direction.NE, rotation_deg=45)
    assert right.right_sector and not wrong.right_sector
    assert report([], [right, wrong]).sector_rate == 0.5


def test_manifest_rows(tmp_path: Path) -> None:
    (tmp_path / "a.jpg").write_bytes(b"")
    (tmp_path / "MANIFEST.csv").write_text(
        "file,label,direction,source,notes\na.jpg,pointing,up_left,cam1,x\na.jpg,far,,,\nk.csv,fist,,,\n")
    skipped: list[str] = []
    [sample] = load_manifest(tmp_path / "MANIFEST.csv", skipped)
    assert (sample.label, sample.direction) == ("pointing", Direction.NW)
    assert (sample.source, sample.notes) == ("cam1", "x")
    assert skipped == [f"{tmp_path / 'MANIFEST.csv'}:3: label 'far'"]


def test_manifest_without_a_label_column_is_refused(tmp_path: Path) -> None:
    (tmp_path / "MANIFEST.csv").write_text("file\na.jpg\n")
    with pytest.raises(ManifestError, match=r"MANIFEST.csv:1: missing column\(s\) label"):
        load_manifest(tmp_path / "MANIFEST.csv")


def test_a_cache_file_from_another_version_is_a_miss(tmp_path: Path) -> None:
    photo = tmp_path / "a.jpg"
    photo.write_bytes(b"x")
    cache = SightingCache(tmp_path / "cache", "models")
    assert cache.get(photo, 0) is None
    (tmp_path / "cache" / cache._name(cache._key(photo, 0))).write_bytes(b"not JSON")
    assert cache.get(photo, 0) is None
    assert cache.refused == 1
