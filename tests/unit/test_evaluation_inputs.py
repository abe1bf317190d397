"""``evaluate``'s inputs are data, never code: the sighting cache and the manifests (issue 24, #3 and #8)."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from supervisor.errors import CacheError, ManifestError
from supervisor.evaluation.manifest import load_manifest
from supervisor.evaluation.scoring import Sample
from supervisor.evaluation.sighting import Sighting
from supervisor.evaluation.sighting_cache import SightingCache, sighting_to_json
from supervisor.gestures.face import FaceZone
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.vocabulary import Direction


def _sighting(rotation: int = 0) -> Sighting:
    rng = np.random.default_rng(3)
    hand = HandLandmarks(rng.random((21, 3)), rng.random((21, 3)) - 0.5, "Left", 0.75, 640, 480)
    again = HandLandmarks(rng.random((21, 3)), rng.random((21, 3)) - 0.5, "Right", 0.5, 640, 480)
    return Sighting(
        sample=Sample("a.jpg", "pointing", "cam", Direction.NE, "n"), rotation_deg=rotation, hands=(hand,),
        looks=("second",), faces=(FaceZone((1.5, 2.25), 30.0),), first_look_hands=0,
        second_look_ran=True, second_look_s=0.012, first_look_s=0.03, zoom_out_ran=False,
        rereads=((again, hand),),
    )


def _photo(tmp_path: Path) -> Path:
    photo = tmp_path / "a.jpg"
    photo.write_bytes(b"x")
    return photo


class _Exploit:
    """What an attacker plants: unpickling it runs ``os.system``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return os.system, (f"touch {self.marker}",)


def test_a_cached_sighting_comes_back_exactly(tmp_path: Path) -> None:
    photo, original = _photo(tmp_path), _sighting(45)
    with SightingCache(tmp_path / "cache", "models") as cache:
        cache.put(photo, original)
        back = cache.get(photo, 45)
        assert cache.get(photo, 0) is None  # another rotation is another entry
    assert back is not None
    assert sighting_to_json(back) == sighting_to_json(original)
    assert np.array_equal(back.hands[0].image, original.hands[0].image)
    assert back.operator_rereads()[0].handedness == "Right"  # the re-reads come back too


def test_a_planted_pickle_is_not_run(tmp_path: Path) -> None:
    photo, marker = _photo(tmp_path), tmp_path / "owned"
    with SightingCache(tmp_path / "cache", "models") as cache:
        cache.put(photo, _sighting())
        [entry] = (tmp_path / "cache").iterdir()
        entry.write_bytes(pickle.dumps(_Exploit(marker)))
        assert cache.get(photo, 0) is None
        assert cache.refused == 1
    assert not marker.exists()


@pytest.mark.parametrize("mutation", [
    lambda d: d["sighting"]["hands"][0].update(image=[[0.1, 0.2]] * 21),
    lambda d: d["sighting"]["hands"][0].update(image_width=True),
    lambda d: d["sighting"]["hands"][0].update(handedness=["Left"]),
    lambda d: d["sighting"].update(looks=["mine"]),
    lambda d: d["sighting"].update(rereads=[[], []]),  # not one per hand
    lambda d: d["sighting"]["rereads"][0][0].update(world=[[0.0]] * 21),
    lambda d: d["sighting"].update(rotation_deg="45"),
    lambda d: d["sighting"]["sample"].update(direction="UP"),
    lambda d: d["sighting"].pop("faces"),
    lambda d: d.update(format=7),
    lambda d: d.update(sighting=[1] * 10),
])  # fmt: skip
def test_a_cache_file_of_the_wrong_shape_is_a_counted_miss(tmp_path: Path, mutation: object) -> None:
    import json

    photo = _photo(tmp_path)
    with SightingCache(tmp_path / "cache", "models") as cache:
        cache.put(photo, _sighting())
        [entry] = (tmp_path / "cache").iterdir()
        document = json.loads(entry.read_text())
        mutation(document)  # type: ignore[operator]
        entry.write_text(json.dumps(document))
        assert cache.get(photo, 0) is None
        assert cache.refused == 1


def test_a_symlink_or_fifo_in_the_cache_is_not_followed(tmp_path: Path) -> None:
    photo, secret = _photo(tmp_path), tmp_path / "secret"
    secret.write_text("{}")
    with SightingCache(tmp_path / "cache", "models") as cache:
        name = cache._name(cache._key(photo, 0))
        (tmp_path / "cache" / name).symlink_to(secret)
        assert cache.get(photo, 0) is None
        (tmp_path / "cache" / name).unlink()
        os.mkfifo(tmp_path / "cache" / name)
        assert cache.get(photo, 0) is None  # returns at once: a FIFO is never read
        assert cache.refused == 2


def test_a_new_cache_folder_is_private(tmp_path: Path) -> None:
    SightingCache(tmp_path / "cache", "models").close()
    assert (tmp_path / "cache").stat().st_mode & 0o777 == 0o700


def test_a_cache_folder_others_can_write_is_refused(tmp_path: Path) -> None:
    folder = tmp_path / "cache"
    folder.mkdir(mode=0o700)
    folder.chmod(0o1777)  # what /tmp/seen is when someone else made it for everyone
    with pytest.raises(CacheError, match="writable by group or others"):
        SightingCache(folder, "models")


def test_a_cache_folder_of_another_user_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    folder = tmp_path / "cache"
    folder.mkdir(mode=0o700)
    real = os.geteuid()
    monkeypatch.setattr(os, "geteuid", lambda: real + 1)  # we are now someone else than its owner
    with pytest.raises(CacheError, match=f"owned by uid {real}, not by you"):
        SightingCache(folder, "models")


def test_a_symlinked_cache_folder_is_refused(tmp_path: Path) -> None:
    (tmp_path / "real").mkdir(mode=0o700)
    (tmp_path / "cache").symlink_to(tmp_path / "real")
    with pytest.raises(CacheError, match="is a symlink"):
        SightingCache(tmp_path / "cache", "models")


# --- manifests ---------------------------------------------------------------------------------
def _manifest(tmp_path: Path, body: bytes | str, photos: tuple[str, ...] = ("a.jpg",)) -> Path:
    for name in photos:
        (tmp_path / name).write_bytes(b"x")
    manifest = tmp_path / "MANIFEST.csv"
    manifest.write_bytes(body.encode() if isinstance(body, str) else body)
    return manifest


def test_a_huge_csv_field_is_one_message_with_its_line(tmp_path: Path) -> None:
    manifest = _manifest(tmp_path, "file,label,notes\na.jpg,fist,ok\na.jpg,fist," + "x" * 200_000 + "\n")
    with pytest.raises(ManifestError, match=r"MANIFEST.csv:3: not a CSV row \(field larger than"):
        load_manifest(manifest)


def test_a_manifest_that_is_not_utf8_names_its_line(tmp_path: Path) -> None:
    manifest = _manifest(tmp_path, b"file,label\na.jpg,fist\nb\xff.jpg,fist\n")
    with pytest.raises(ManifestError, match=r"MANIFEST.csv:3: not UTF-8 text"):
        load_manifest(manifest)


def test_a_fifo_manifest_or_photo_is_named_as_a_fifo(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "MANIFEST.csv")
    with pytest.raises(ManifestError, match=r"MANIFEST.csv: is a FIFO \(named pipe\), not a file"):
        load_manifest(tmp_path / "MANIFEST.csv")
    os.mkfifo(tmp_path / "b.jpg")
    (tmp_path / "M2.csv").write_text("file,label\nb.jpg,fist\n")
    with pytest.raises(ManifestError, match=r"M2.csv:2: file: .*b.jpg is a FIFO"):
        load_manifest(tmp_path / "M2.csv")


@pytest.mark.parametrize(("name", "why"), [
    ("../outside.jpg", "a path with '..'"),
    ("sub/../../outside.jpg", "a path with '..'"),
    ("{outside}", "an absolute path"),
    ("link.jpg", "a symlink leading out of the folder"),
])  # fmt: skip
def test_a_photo_outside_the_manifest_folder_is_refused_unless_allowed(
    tmp_path: Path, name: str, why: str
) -> None:
    folder = tmp_path / "set"
    (folder / "sub").mkdir(parents=True)
    outside = tmp_path / "outside.jpg"
    outside.write_bytes(b"x")
    (folder / "link.jpg").symlink_to(outside)
    name = name.format(outside=outside)
    manifest = _manifest(folder, f"file,label\n{name},fist\n", photos=())
    with pytest.raises(ManifestError, match=rf"MANIFEST.csv:2: file: .* is {why}.*--allow-outside"):
        load_manifest(manifest)
    [sample] = load_manifest(manifest, allow_outside=True)
    assert sample.file == name


@pytest.mark.parametrize("body", [
    b"file,label\n../x.jpg,fist\n", b"file,label\n\xff.jpg,fist\n",
    b"file,label\na.jpg,fist," + b"y" * 140_000,
    b"file\na.jpg\n", b"file,label\na.jpg,far\n",
])  # fmt: skip
def test_evaluate_exits_2_with_one_line_for_every_manifest_problem(tmp_path: Path, body: bytes) -> None:
    manifest = _manifest(tmp_path, body)
    proc = subprocess.run([sys.executable, "-m", "supervisor", "evaluate", str(manifest)],
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"evaluate: {manifest}:") and proc.stderr.count("\n") == 1, proc.stderr
