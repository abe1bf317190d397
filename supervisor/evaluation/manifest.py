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
"""

from __future__ import annotations

import csv
from pathlib import Path

from supervisor.errors import ManifestError
from supervisor.evaluation.scoring import LABELS, Sample
from supervisor.vocabulary import Direction

IMAGE_SUFFIXES = frozenset({".jpg", ".jpeg", ".png", ".bmp", ".webp"})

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


def load_manifest(manifest: Path, skipped: list[str] | None = None) -> list[Sample]:
    """The photo rows of ``manifest``, with paths relative to its folder.

    ``skipped`` (when given) receives one ``"file:line: label 'x'"`` per row with another label.

    Raises:
        ManifestError: the file is missing, has no ``file``/``label`` column, a row has an
            unknown direction, a listed photo does not exist, or there is no gesture row.
    """
    if not manifest.is_file():
        raise ManifestError(f"{manifest}: not found")
    folder = manifest.parent
    samples = []
    with manifest.open(newline="", encoding="utf-8-sig") as handle:
        reader = csv.DictReader(handle)
        missing = {"file", "label"} - set(reader.fieldnames or ())
        if missing:
            raise ManifestError(f"{manifest}:1: missing column(s) {', '.join(sorted(missing))}")
        for line, row in enumerate(reader, start=2):
            where = f"{manifest}:{line}"
            file = (row.get("file") or "").strip()
            if Path(file).suffix.lower() not in IMAGE_SUFFIXES:
                continue
            label = (row.get("label") or "").strip()
            if label not in LABELS:
                if skipped is not None:
                    skipped.append(f"{where}: label {label!r}")
                continue
            if not (folder / file).is_file():
                raise ManifestError(f"{where}: file: {folder / file} not found")
            source = (row.get("source") or row.get("source_repo") or "all").strip() or "all"
            samples.append(Sample(
                file=file,
                label=label,
                source=source,
                direction=_direction(row.get("direction") or "", where),
                notes=(row.get("notes") or "").strip(),
            ))
    if not samples:
        raise ManifestError(f"{manifest}: no gesture rows (labels: {', '.join(LABELS)})")
    return samples
