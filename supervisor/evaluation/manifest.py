"""Read a labelled-photo ``MANIFEST.csv`` (the format: docs/recognition.md).

Columns (a header row names them; order and extra columns do not matter):

- ``file`` (required): the photo, relative to the folder of the manifest;
- ``label`` (required): ``open_palm``, ``fist``, ``pointing``, ``thumbs_up``, ``peace`` or
  ``negative`` (any other hand shape, or no hand);
- ``direction`` (pointing only, optional): where the finger points in the image: ``up``,
  ``down``, ``left``, ``right``, ``up_left``, ``up_right``, ``down_left``, ``down_right`` or a
  sector ``N``, ``NE``, ... ``NW``;
- ``source`` (optional): which camera / people the photo comes from; figures are given per
  source. Without it, ``source_repo`` is used, else every photo is one source ``all``;
- ``notes`` (optional): shown with the worst files.

Rows whose ``file`` is not an image (``.jpg``, ``.jpeg``, ``.png``, ``.bmp``, ``.webp``) are
skipped, and so are rows with another label (the shared data set also lists photos of people
for the distance model, labelled ``near``/``medium``/``far``); :func:`load_manifest` reports
those so that a misspelt label is seen, not silently dropped.

A manifest is input, not trusted code: it is read up to :data:`MAX_MANIFEST_BYTES` from a
regular file only (a FIFO is never opened), every problem is one :class:`ManifestError` naming
file and line, and a photo must lie inside the manifest's folder (no absolute path, no ``..``,
no symlink leading out) unless the caller allows it (``evaluate --allow-outside``): ``evaluate``
may run as root, and a manifest from someone else must not make it read root's files.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from supervisor.errors import ManifestError
from supervisor.evaluation.scoring import LABELS, Sample
from supervisor.perception.frames import not_a_regular_file
from supervisor.vocabulary import Direction

IMAGE_SUFFIXES = frozenset({".jpg", ".jpeg", ".png", ".bmp", ".webp"})
# the shared data set's two manifests are 0.4 MB together; 64 MiB is far beyond any real one
MAX_MANIFEST_BYTES = 64 * 1024 * 1024

_WORDS = {
    "up": Direction.N, "down": Direction.S, "left": Direction.W, "right": Direction.E,
    "up_left": Direction.NW, "up_right": Direction.NE,
    "down_left": Direction.SW, "down_right": Direction.SE,
}


def _direction(text: str, where: str) -> Direction | None:
    text = text.strip()
    if not text:
        return None
    if text.lower() in _WORDS:
        return _WORDS[text.lower()]
    try:
        return Direction(text.upper())
    except ValueError:
        raise ManifestError(f"{where}: direction: unknown direction {text!r}") from None


def read_manifest_text(manifest: Path) -> str:
    """The manifest's text: a regular UTF-8 file of at most :data:`MAX_MANIFEST_BYTES`.

    Raises:
        ManifestError: missing, not a regular file (a FIFO is never opened), too large,
            unreadable or not UTF-8.
    """
    problem = not_a_regular_file(manifest)
    if problem is not None:
        raise ManifestError(f"{manifest}: {problem}")
    try:
        with manifest.open("rb") as handle:
            data = handle.read(MAX_MANIFEST_BYTES + 1)
    except OSError as exc:
        raise ManifestError(f"{manifest}: cannot be read ({exc.strerror or exc})") from None
    if len(data) > MAX_MANIFEST_BYTES:
        raise ManifestError(f"{manifest}: larger than {MAX_MANIFEST_BYTES // (1024 * 1024)} MiB")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise ManifestError(f"{manifest}:{line}: not UTF-8 text (byte {exc.start})") from None


def photo_outside(folder: Path, file: str) -> str | None:
    """Why ``file`` (as the manifest names it) lies outside ``folder``, or None when it is inside."""
    if Path(file).is_absolute():
        return "an absolute path"
    if ".." in Path(file).parts:
        return "a path with '..'"
    try:
        inside = (folder / file).resolve().is_relative_to(folder.resolve())
    except (OSError, RuntimeError, ValueError):  # a symlink loop, a NUL byte
        return None  # not outside; the existence check names what is wrong with it
    return None if inside else "a symlink leading out of the folder"


def load_manifest(manifest: Path, skipped: list[str] | None = None, *,
                  allow_outside: bool = False) -> list[Sample]:
    """The photo rows of ``manifest``, with paths relative to its folder.

    ``skipped`` (when given) receives one ``"file:line: label 'x'"`` per row with another label.
    ``allow_outside``: accept photos outside the manifest's folder (see the module docstring).

    Raises:
        ManifestError: the file is unreadable (see :func:`read_manifest_text`), is not CSV, has
            no ``file``/``label`` column, a row has an unknown direction, a listed photo is
            missing, not a regular file or outside the folder, or there is no gesture row.
    """
    text = read_manifest_text(manifest)
    folder = manifest.parent
    samples = []
    reader = csv.DictReader(io.StringIO(text, newline=""))
    try:
        missing = {"file", "label"} - set(reader.fieldnames or ())
        if missing:
            raise ManifestError(f"{manifest}:1: missing column(s) {', '.join(sorted(missing))}")
        for row in reader:
            samples.extend(_photo_row(row, f"{manifest}:{reader.line_num}", folder, skipped, allow_outside))
    except csv.Error as exc:  # a field over csv's limit (128 KiB), a NUL byte, a stray quote
        # line_num counts the lines of the rows read whole; the bad row starts on the next one
        raise ManifestError(f"{manifest}:{reader.line_num + 1}: not a CSV row ({exc})") from None
    if not samples:
        raise ManifestError(f"{manifest}: no gesture rows (labels: {', '.join(LABELS)})")
    return samples


def _photo_row(row: dict[str | None, str | list[str] | None], where: str, folder: Path,
               skipped: list[str] | None, allow_outside: bool) -> list[Sample]:
    def field(name: str) -> str:
        value = row.get(name)
        return value.strip() if isinstance(value, str) else ""

    file = field("file")
    if Path(file).suffix.lower() not in IMAGE_SUFFIXES:
        return []
    label = field("label")
    if label not in LABELS:
        if skipped is not None:
            skipped.append(f"{where}: label {label!r}")
        return []
    outside = None if allow_outside else photo_outside(folder, file)
    if outside is not None:
        raise ManifestError(f"{where}: file: {file!r} is {outside}; photos must lie in the manifest's "
                            "folder (evaluate --allow-outside to accept it)")
    problem = not_a_regular_file(folder / file)
    if problem is not None:
        raise ManifestError(f"{where}: file: {folder / file} {problem}")
    return [Sample(
        file=file,
        label=label,
        source=field("source") or field("source_repo") or "all",
        direction=_direction(field("direction"), where),
        notes=field("notes"),
    )]
