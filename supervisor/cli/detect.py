"""``gesture-supervisor detect PATH... [--json]``: what the perception sees, per image or frame.

Each image gives one JSON object (``--json``) or one line::
    {"file": "a.jpg", "hands": [{"gesture": "pointing", "confidence": 0.93, "direction": "NE",
     "angle_deg": 41.0, "handedness": "Left", "score": 0.98, "bbox": [x, y, w, h]}],
     "persons": [{"distance_m": 2.4, "uncertainty_m": 0.3, "zone": "clear", "score": 0.9,
     "bbox": [x, y, w, h]}]}

Hands come in operator-rule order (largest first). A video gives one object per frame with
``"frame"`` and ``"t"`` (media seconds) added; a folder stands for the images in it; a live
source spec (``camera:0``, ``stream:URL``, ``gst:PIPELINE``) gives its first ``--max-frames``. The answers
are per image, unsmoothed; ``--smoothed`` runs videos through the daemon's full pipeline and adds
``track_id`` and ``filtered`` (gesture, confidence, direction after the evidence filter).

A file that cannot be read gives ``{"file": ..., "error": ...}`` (and a line on stderr), the
other files are still processed, and the exit code is 2. Missing or wrong models: exit 2 with
the message saying how to get them; a MediaPipe failure while running: exit 1.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from supervisor.cli._help import add_command
from supervisor.cli._perception import add_config_argument, load_cli_config
from supervisor.errors import ModelError, ModelLoadError, SourceError

if TYPE_CHECKING:
    from supervisor.config.schema import SupervisorConfig
    from supervisor.perception.landmarkers import RunMode
    from supervisor.perception.pipeline import PerceptionPipeline


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(
        sub, "detect", "hands, gestures and people in images or video files",
        examples=[
            "gesture-supervisor detect photo.jpg",
            "gesture-supervisor detect photos/ --json > found.jsonl",
            "gesture-supervisor detect clip.mp4 --smoothed --no-pose",
            "gesture-supervisor detect camera:0 --max-frames 10   # is the camera seen, and how far am I?",
        ],
        exit_codes={0: "every input processed", 1: "MediaPipe failed while running",
                    2: "an unreadable input, or missing or wrong models (says how to get them)"},
    )  # fmt: skip
    parser.add_argument("paths", nargs="+", metavar="PATH", help="image, video file or folder of images")
    parser.add_argument("--json", action="store_true", help="one JSON object per image / frame")
    parser.add_argument("--no-pose", action="store_true", help="skip the pose model (no persons)")
    parser.add_argument(
        "--smoothed", action="store_true",
        help="videos: run the full pipeline (tracking, Kalman, evidence filter) and add each hand's "
        "track_id and filtered gesture",
    )
    parser.add_argument(
        "--max-frames", type=int, default=30, metavar="N",
        help="frames to take from a live source (camera:N, stream:URL, gst:PIPELINE); default 30",
    )
    add_config_argument(parser)
    parser.set_defaults(func=run)


def _expand(paths: list[str]) -> Iterator[Path]:
    from supervisor.perception.frames import IMAGE_SUFFIXES  # noqa: PLC0415

    for raw in paths:
        path = Path(raw)
        if path.is_dir():
            files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            yield from files or [path]  # an empty folder is reported, not silently skipped
        else:
            yield path


def _human(record: dict[str, object]) -> str:
    where = str(record["file"]) + (f" frame {record['frame']} t={record['t']}" if "frame" in record else "")
    if "error" in record:
        return f"{where}: ERROR {record['error']}"
    hands = record["hands"]
    persons = record["persons"]
    assert isinstance(hands, list) and isinstance(persons, list)
    parts = []
    for h in hands:
        direction = f" {h['direction']} {h['angle_deg']}°" if h.get("direction") else ""
        parts.append(f"{h['gesture']} {h['confidence']:.2f}{direction} ({h['handedness']})")
    for p in persons:
        distance = "unranged" if p["distance_m"] is None else f"{p['distance_m']} m ±{p['uncertainty_m']}"
        parts.append(f"person {distance} {p['zone'] or ''}".rstrip())
    return f"{where}: " + ("; ".join(parts) if parts else "no hand, no person")


class _Detector:
    """Lazily loaded pipelines: one in IMAGE mode for stills, a fresh VIDEO one per video."""

    def __init__(self, cfg: SupervisorConfig, with_pose: bool) -> None:
        from supervisor.perception.models import ModelKind, resolve_model  # noqa: PLC0415

        self._cfg = cfg
        models = cfg.perception.models
        self._hand = resolve_model(ModelKind.HAND, models).path
        self._pose = resolve_model(ModelKind.POSE, models).path if with_pose else None
        self._still: PerceptionPipeline | None = None

    def pipeline(self, mode: RunMode) -> PerceptionPipeline:
        from supervisor.perception.pipeline import PerceptionPipeline  # noqa: PLC0415

        return PerceptionPipeline(
            self._cfg.perception, self._cfg.proximity, hand_model=self._hand, pose_model=self._pose, mode=mode
        )

    def still(self) -> PerceptionPipeline:
        from supervisor.perception.landmarkers import RunMode  # noqa: PLC0415

        if self._still is None:
            self._still = self.pipeline(RunMode.IMAGE)
        return self._still

    def close(self) -> None:
        if self._still is not None:
            self._still.close()


def _records(
    detector: _Detector, path: Path, max_frames: int, smoothed: bool
) -> Iterator[dict[str, object]]:
    from supervisor.perception.frames import (  # noqa: PLC0415
        IMAGE_SUFFIXES,
        Frame,
        SourceKind,
        SourceSpec,
        open_source,
        parse_source_spec,
        read_image,
    )
    from supervisor.perception.landmarkers import RunMode  # noqa: PLC0415
    from supervisor.perception.pipeline import WAIT_FOR_OWN_POSE_S  # noqa: PLC0415
    from supervisor.perception.report import result_dict  # noqa: PLC0415

    if path.is_dir():
        raise SourceError(f"folder {path}: no images in it ({', '.join(sorted(IMAGE_SUFFIXES))})")
    if path.suffix.lower() in IMAGE_SUFFIXES:
        image = read_image(path)
        yield {"file": str(path), **result_dict(detector.still().observe(Frame(image, 0.0, 0)))}
        return
    frames = 0
    spec = SourceSpec(SourceKind.VIDEO, str(path))
    if not path.exists() and (live := parse_source_spec(str(path))).live:
        spec = live
    limit = max_frames if spec.live else None
    with open_source(spec) as source, detector.pipeline(RunMode.VIDEO) as pipe:
        for frame in source:
            if limit is not None and frames >= limit:
                break
            frames += 1
            # every frame its own pose, as offline results should be (the daemon does not wait)
            result = pipe.process(frame, pose_wait_s=WAIT_FOR_OWN_POSE_S) if smoothed else pipe.observe(frame)
            found = result_dict(result)
            yield {"file": str(path), "frame": frame.index, "t": round(frame.t_capture, 3), **found}
    if frames == 0:
        raise SourceError(f"{spec}: no frame could be decoded (empty or corrupt?)")


def run(args: argparse.Namespace) -> int:
    cfg = load_cli_config(args, "detect")
    if cfg is None:
        return 2
    try:
        detector = _Detector(cfg, with_pose=cfg.perception.pose.enabled and not args.no_pose)
    except ModelError as exc:
        print(f"detect: {exc}", file=sys.stderr)
        return 2
    status = 0
    try:
        for path in _expand(args.paths):
            try:
                for record in _records(detector, path, args.max_frames, args.smoothed):
                    print(json.dumps(record) if args.json else _human(record), flush=True)
            except SourceError as exc:
                status = 2
                print(f"detect: {exc}", file=sys.stderr)
                if args.json:
                    print(json.dumps({"file": str(path), "error": str(exc)}), flush=True)
            except ModelError as exc:
                print(f"detect: {exc}", file=sys.stderr)
                return 2 if isinstance(exc, ModelLoadError) else 1
    finally:
        detector.close()
    return status
