"""``evaluate --cache DIR``: sightings kept on disk as JSON, never as code.

The cache once held pickles, and ``pickle.loads`` runs whatever a file says: a local user who
owned the folder (or created it first in ``/tmp``, as ``evaluate --help``'s example did) could
make the next ``evaluate`` run by root run their code. Now a file is plain JSON with a format
version and the key it was written for; reading checks every field's type and shape, and
anything else is a miss (looked at again), counted in :attr:`SightingCache.refused`.

The folder must be a real directory (not a symlink) owned by the user running ``evaluate`` and
not writable by group or others; otherwise :class:`~supervisor.errors.CacheError`. It is opened
once, and every file is opened relative to that handle with ``O_NOFOLLOW`` and must be a regular
file of ours, so swapping the folder or planting a symlink after the check changes nothing.
Files are written to a temporary name and renamed, so a reader never sees half a file.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import stat
from pathlib import Path
from typing import Any

import numpy as np

from supervisor.errors import CacheError
from supervisor.evaluation.scoring import Sample
from supervisor.evaluation.sighting import LOOKS, Sighting
from supervisor.gestures.face import FaceZone
from supervisor.gestures.landmarks import HandLandmarks
from supervisor.vocabulary import Direction

FORMAT_VERSION = 8  # 1-6 were pickles, 7 had no re-reads; a file of another version is a miss
MAX_FILE_BYTES = 1024 * 1024  # one sighting is ~10 KB per hand
_SCALARS: dict[str, type] = {
    "rotation_deg": int, "first_look_hands": int, "second_look_ran": bool, "second_look_s": float,
    "first_look_s": float, "zoom_out_ran": bool, "zoom_out_s": float, "close_up_ran": bool,
    "close_up_s": float,
}  # fmt: skip


class SightingCache:
    """Sightings on disk, keyed by photo (path, size, mtime), rotation and the pipeline's models."""

    def __init__(self, folder: Path | None, models_key: str) -> None:
        """Open (create, mode 0700) ``folder``; None: no cache.

        Raises:
            CacheError: the folder is a symlink, not a directory, not ours, or group/world-writable.
        """
        self._models = models_key
        self._dir_fd: int | None = None
        self.refused = 0  # files present but not a valid sighting of this version and key
        self.unwritten = 0  # sightings that could not be written (full disk, ...)
        if folder is not None:
            self._dir_fd = open_private_folder(folder)

    def close(self) -> None:
        if self._dir_fd is not None:
            os.close(self._dir_fd)
            self._dir_fd = None

    def __enter__(self) -> SightingCache:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def _key(self, photo: Path, rotation: int) -> str:
        info = photo.stat()
        photo_key = f"{photo.resolve()}|{info.st_size}|{info.st_mtime_ns}"
        return f"{FORMAT_VERSION}|{self._models}|{photo_key}|{rotation}"

    @staticmethod
    def _name(key: str) -> str:
        return hashlib.sha256(key.encode()).hexdigest()[:24] + ".json"

    def get(self, photo: Path, rotation: int) -> Sighting | None:
        if self._dir_fd is None:
            return None
        key = self._key(photo, rotation)
        data = self._read(self._name(key))
        if data is None:
            return None
        try:
            document = json.loads(data)
            if document.get("format") != FORMAT_VERSION or document.get("key") != key:
                raise ValueError("another version or photo")
            return sighting_from_json(document["sighting"])
        except (ValueError, TypeError, KeyError, AttributeError, RecursionError):
            self.refused += 1
            return None

    def _read(self, name: str) -> bytes | None:
        assert self._dir_fd is not None
        try:
            fd = os.open(name, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK, dir_fd=self._dir_fd)
        except FileNotFoundError:
            return None
        except OSError:  # a symlink (ELOOP) or unreadable: not ours
            self.refused += 1
            return None
        try:
            info = os.fstat(fd)
            if not stat.S_ISREG(info.st_mode) or info.st_uid != os.geteuid() or info.st_size > MAX_FILE_BYTES:
                self.refused += 1
                return None
            with os.fdopen(fd, "rb", closefd=False) as handle:
                return handle.read(MAX_FILE_BYTES + 1)
        finally:
            os.close(fd)

    def put(self, photo: Path, sighting: Sighting) -> None:
        if self._dir_fd is None:
            return
        key = self._key(photo, sighting.rotation_deg)
        name = self._name(key)
        text = json.dumps({"format": FORMAT_VERSION, "key": key, "sighting": sighting_to_json(sighting)})
        temporary = f".{name}.{os.getpid()}.tmp"
        try:
            with contextlib.suppress(FileNotFoundError):  # left by a run that was killed
                os.unlink(temporary, dir_fd=self._dir_fd)
            fd = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600,
                         dir_fd=self._dir_fd)  # fmt: skip
            with os.fdopen(fd, "w", encoding="utf-8") as handle:
                handle.write(text)
            os.replace(temporary, name, src_dir_fd=self._dir_fd, dst_dir_fd=self._dir_fd)
        except OSError:  # a full disk costs the next run time, not this one's answer
            self.unwritten += 1


def open_private_folder(folder: Path) -> int:
    """A handle on ``folder`` (created 0700 when missing) after checking it is safely ours.

    Raises:
        CacheError: see :class:`SightingCache`.
    """
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    except OSError as exc:
        if exc.errno in (errno.ELOOP, errno.ENOTDIR) and folder.is_symlink():
            raise CacheError(f"--cache {folder}: is a symlink; name the folder itself") from None
        if exc.errno in (errno.ENOTDIR, errno.EEXIST):
            raise CacheError(f"--cache {folder}: not a directory") from None
        raise CacheError(f"--cache {folder}: {exc.strerror or exc}") from None
    info = os.fstat(fd)
    problem = None
    if info.st_uid != os.geteuid():
        problem = f"owned by uid {info.st_uid}, not by you (uid {os.geteuid()})"
    elif info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        problem = f"writable by group or others (mode {stat.S_IMODE(info.st_mode):04o}); chmod go-w it"
    if problem is not None:
        os.close(fd)
        raise CacheError(f"--cache {folder}: {problem}; a cache that others can write is not used")
    return fd


# --- JSON form ----------------------------------------------------------------------------------
def sighting_to_json(s: Sighting) -> dict[str, Any]:
    return {
        "sample": {"file": s.sample.file, "label": s.sample.label, "source": s.sample.source,
                   "direction": s.sample.direction.value if s.sample.direction else None,
                   "notes": s.sample.notes},
        "hands": [_hand_to_json(h) for h in s.hands],
        "looks": list(s.looks),
        "rereads": [[_hand_to_json(h) for h in reads] for reads in s.rereads],
        "faces": [{"mouth_px": list(f.mouth_px), "width_px": f.width_px} for f in s.faces],
        **{name: getattr(s, name) for name in _SCALARS},
    }  # fmt: skip


def _hand_to_json(h: HandLandmarks) -> dict[str, Any]:
    return {"image": h.image.tolist(), "world": h.world.tolist(), "handedness": h.handedness,
            "handedness_score": h.handedness_score, "image_width": h.image_width,
            "image_height": h.image_height}  # fmt: skip


def _hand_from_json(h: dict[str, Any]) -> HandLandmarks:
    return HandLandmarks(_floats(h["image"], (21, 3)), _floats(h["world"], (21, 3)),
                         _typed(h["handedness"], str), _typed(h["handedness_score"], float),
                         _typed(h["image_width"], int), _typed(h["image_height"], int))


def _typed(value: object, kind: type) -> Any:
    if kind is bool:
        ok = isinstance(value, bool)
    else:  # bool is an int in Python: a number field must not accept true; a float field takes 1
        ok = isinstance(value, (int, float) if kind is float else kind) and not isinstance(value, bool)
    if not ok:
        raise TypeError(f"expected {kind.__name__}, got {type(value).__name__}")
    return float(value) if kind is float else value  # type: ignore[arg-type]


def _floats(value: object, shape: tuple[int, ...]) -> np.ndarray[Any, np.dtype[np.float64]]:
    array = np.asarray(value, dtype=np.float64)  # ValueError/TypeError on anything but numbers
    if array.shape != shape:
        raise ValueError(f"expected shape {shape}, got {array.shape}")
    return array


def sighting_from_json(data: dict[str, Any]) -> Sighting:
    """The sighting a :func:`sighting_to_json` document describes.

    Raises:
        ValueError, TypeError, KeyError, AttributeError: anything else.
    """
    sample = data["sample"]
    direction = sample["direction"]
    hands = tuple(_hand_from_json(h) for h in data["hands"])
    looks = tuple(_typed(look, str) for look in data["looks"])
    if len(looks) != len(hands) or not set(looks) <= LOOKS:
        raise ValueError("looks do not match the hands")
    rereads = tuple(tuple(_hand_from_json(h) for h in reads) for reads in data["rereads"])
    if rereads and len(rereads) != len(hands):
        raise ValueError("re-reads do not match the hands")
    faces = tuple(FaceZone(tuple(_floats(f["mouth_px"], (2,)).tolist()), _typed(f["width_px"], float))
                  for f in data["faces"])
    return Sighting(
        sample=Sample(_typed(sample["file"], str), _typed(sample["label"], str),
                      _typed(sample["source"], str), None if direction is None else Direction(direction),
                      _typed(sample["notes"], str)),
        hands=hands,
        looks=looks,
        faces=faces,
        rereads=rereads,
        **{name: _typed(data[name], kind) for name, kind in _SCALARS.items()},
    )
