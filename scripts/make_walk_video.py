#!/usr/bin/env python3
"""Make the README walk's video, ``docs/walk/walk.mp4``, from the development photos.

Each segment holds one photo (letterboxed into 640x480) for some seconds at 10 frames/s, in the
order the walk needs: a wall to give the operator time to ``reset``, a thumbs up (a reset by
gesture, should the typed one come late), pointing up (the base drives forward), the wall (hand
lost: it stops), an open palm (e-stop), a thumbs up (reset), a fist (home), the wall.

Only photos whose repositories state a licence that allows redistribution are used (Apache-2.0
and MIT; ``docs/walk/CREDITS.md`` names each source, commit and path). They are hand close-ups:
the pose model finds nobody in them, or at times a "person" some metres away, beyond the distance
that keeps the base still. Each photo was checked, in a video as the daemon reads it, to read as
its gesture on every frame with the first look (``gesture-supervisor detect VIDEO``): a hand the
pipeline finds only with its close-up look costs a second model run per frame, and a busy
computer then lets the evidence go stale (the first pointing photo did).

    scripts/make_walk_video.py [--data ../shared/data] [--out docs/walk/walk.mp4]
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
WIDTH, HEIGHT, FPS = 640, 480, 10.0
WALL = "gestures/negative/ruchit__background_no_hand__background_20250619_191256_715584.jpg"
THUMBS_UP = "gestures/thumbs_up/ruchit__thumbs_up__thumbs_up_20250619_123348_254615.jpg"
POINTING = "gestures/pointing/sld__digit1__IMG_1190.jpg"
OPEN_PALM = "gestures/open_palm/sld__digit5__IMG_1133.jpg"
FIST = "gestures/fist/subhih__0-hand__3_pic00064.jpg"
# (photo, seconds, caption): the walk's story
SEGMENTS: tuple[tuple[str, float, str], ...] = (
    (WALL, 15.0, "nobody: time to reset"),
    (THUMBS_UP, 4.0, "thumbs up 2 s: reset"),
    (WALL, 2.0, ""),
    (POINTING, 8.0, "pointing up: drive forward"),
    (WALL, 3.0, "hand lost: stop"),
    (OPEN_PALM, 3.0, "open palm: e-stop"),
    (WALL, 3.0, ""),
    (THUMBS_UP, 4.0, "thumbs up 2 s: reset"),
    (WALL, 2.0, ""),
    (FIST, 8.0, "fist: home"),
    (WALL, 13.0, "the end"),
)
REDISTRIBUTABLE = ("Apache-2.0", "MIT")


def letterbox(image: np.ndarray) -> np.ndarray:
    h, w = image.shape[:2]
    scale = min(WIDTH / w, HEIGHT / h)
    size = (round(w * scale), round(h * scale))
    resized = cv2.resize(image, size, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_CUBIC)
    canvas = np.full((HEIGHT, WIDTH, 3), 96, dtype=np.uint8)
    x, y = (WIDTH - size[0]) // 2, (HEIGHT - size[1]) // 2
    canvas[y:y + size[1], x:x + size[0]] = resized
    return canvas


def caption(frame: np.ndarray, text: str, t: float) -> np.ndarray:
    out = frame.copy()
    label = f"{t:4.1f} s  {text}" if text else f"{t:4.1f} s"
    cv2.rectangle(out, (0, HEIGHT - 22), (WIDTH, HEIGHT), (0, 0, 0), -1)
    cv2.putText(out, label, (6, HEIGHT - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def manifest_rows(data: Path) -> dict[str, dict[str, str]]:
    with open(data / "MANIFEST.csv", newline="", encoding="utf-8") as handle:
        return {row["file"]: row for row in csv.DictReader(handle)}


def credits(rows: dict[str, dict[str, str]]) -> str:
    lines = [
        "# The walk video's sources",
        "",
        "`walk.mp4` is made by `scripts/make_walk_video.py` from these photos of the development set",
        "(`../shared/data`), unmodified but for scaling into a 640x480 frame and a caption bar. Each",
        "comes from a public repository whose licence allows redistribution:",
        "",
        "| photo | repository | commit | path | licence |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name in dict.fromkeys(seg[0] for seg in SEGMENTS):
        row = rows[name]
        lines.append(f"| {Path(name).name} | {row['source_repo']} | {row['source_commit'][:10]} | "
                     f"{row['source_path']} | {row['license']} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "walk" / "walk.mp4")
    args = parser.parse_args()
    rows = manifest_rows(args.data)
    for name, _, _ in SEGMENTS:
        licence = rows[name]["license"]
        if not licence.startswith(REDISTRIBUTABLE):
            print(f"{name}: licence {licence!r} does not allow shipping it", file=sys.stderr)
            return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(args.out), cv2.VideoWriter.fourcc(*"mp4v"), FPS, (WIDTH, HEIGHT))
    if not writer.isOpened():
        print(f"cannot write {args.out}", file=sys.stderr)
        return 1
    frames = 0
    for name, seconds, text in SEGMENTS:
        image = cv2.imread(str(args.data / name), cv2.IMREAD_COLOR)
        if image is None:
            print(f"cannot read {args.data / name}", file=sys.stderr)
            return 1
        base = letterbox(image)
        for _ in range(round(seconds * FPS)):
            writer.write(caption(base, text, frames / FPS))
            frames += 1
    writer.release()
    (args.out.parent / "CREDITS.md").write_text(credits(rows), encoding="utf-8")
    print(f"{args.out}: {frames} frames, {frames / FPS:.0f} s, {args.out.stat().st_size / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
