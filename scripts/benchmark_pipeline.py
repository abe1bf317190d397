#!/usr/bin/env python3
"""Per-stage latency of the perception pipeline and the core, on a real image and a real video.

Stages: decode (JPEG decode / video frame read), hand (HandLandmarker), pose (PoseLandmarker),
distance (person ranging), smoothing (track ids, landmark Kalman filters, person tracker),
classification (classifier + evidence filter + operator), core (``SupervisorCore.step``), and
total (decode → core). Prints p50 / p90 / p99 / max in milliseconds per stage. A measurement,
not a test: numbers depend on the machine and its load (say so when quoting them).

    .venv/bin/python scripts/benchmark_pipeline.py [--image IMG] [--video VID] [--repeat 60] [--json]

Models come from GESTURE_SUPERVISOR_HAND_MODEL / GESTURE_SUPERVISOR_POSE_MODEL (or the config);
the data from GESTURE_SUPERVISOR_DATA (default ../shared/data).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from supervisor.core.engine import SupervisorCore  # noqa: E402
from supervisor.errors import (  # noqa: E402
    ConfigError,
    SourceError,
    SupervisorError,
)
from supervisor.files.config_file import load_config  # noqa: E402
from supervisor.perception.frames import Frame  # noqa: E402
from supervisor.perception.landmarkers import RunMode  # noqa: E402
from supervisor.perception.pipeline import PerceptionPipeline  # noqa: E402
from supervisor.vocabulary import TickInputs  # noqa: E402

STAGES = ("decode", "hand", "pose", "distance", "smoothing", "classification", "core", "total")


def _default_data() -> Path:
    return Path(os.environ.get("GESTURE_SUPERVISOR_DATA") or REPO.parent / "shared" / "data")


def _run(
    pipeline: PerceptionPipeline, core: SupervisorCore, frames: list[tuple[Frame, float]]
) -> dict[str, list[float]]:
    """Feed (frame, decode seconds) pairs through pipeline and core; per-stage seconds."""
    samples: dict[str, list[float]] = defaultdict(list)
    for frame, decode_s in frames:
        result = pipeline.process(frame)
        assert result.sample is not None
        sample = result.sample
        inputs = TickInputs(evidence_t=sample.evidence_t, hand=sample.hand, persons=sample.persons)
        start = time.perf_counter()
        core.step(inputs, frame.t_capture)
        core_s = time.perf_counter() - start
        samples["decode"].append(decode_s)
        for stage, seconds in result.timings_s.items():
            samples[stage].append(seconds)
        samples["core"].append(core_s)
        samples["total"].append(decode_s + sum(result.timings_s.values()) + core_s)
    return samples


def _image_frames(path: Path, repeat: int) -> list[tuple[Frame, float]]:
    data = np.fromfile(path, dtype=np.uint8)
    frames = []
    for i in range(repeat):
        start = time.perf_counter()
        image = cv2.imdecode(data, cv2.IMREAD_COLOR)
        frames.append((Frame(image, i / 30.0, i), time.perf_counter() - start))
    return frames


def _video_frames(path: Path, limit: int) -> list[tuple[Frame, float]]:
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise SourceError(f"video file {path}: cannot be opened")
    frames = []
    while len(frames) < limit:
        start = time.perf_counter()
        ok, image = capture.read()
        decode_s = time.perf_counter() - start
        if not ok:
            break
        frames.append((Frame(image, capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0, len(frames)), decode_s))
    capture.release()
    return frames


def _table(samples: dict[str, list[float]]) -> dict[str, dict[str, float]]:
    rows: dict[str, dict[str, float]] = {}
    for stage in STAGES:
        values = np.array(samples.get(stage, []), dtype=float) * 1000.0
        if values.size == 0:
            continue
        rows[stage] = {
            "n": int(values.size),
            "p50": float(np.percentile(values, 50)),
            "p90": float(np.percentile(values, 90)),
            "p99": float(np.percentile(values, 99)),
            "max": float(values.max()),
        }
    return rows


def _print(name: str, rows: dict[str, dict[str, float]]) -> None:
    print(f"\n{name}")
    print(f"  {'stage':15} {'n':>5} {'p50 ms':>8} {'p90 ms':>8} {'p99 ms':>8} {'max ms':>8}")
    for stage, r in rows.items():
        print(f"  {stage:15} {r['n']:5d} {r['p50']:8.2f} {r['p90']:8.2f} {r['p99']:8.2f} {r['max']:8.2f}")


def main() -> int:
    data = _default_data()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=None, help="configuration file (default config/default.yaml)")
    parser.add_argument(
        "--image", type=Path,
        default=data / "gestures/pointing/linto__handup__handup.026b5df0-1ae1-11ec-b478-84ef18797359.jpg",
    )
    parser.add_argument("--video", type=Path, default=data / "people/assemblyai__video__walking.mp4")
    parser.add_argument("--repeat", type=int, default=60, help="times the image is processed")
    parser.add_argument("--frames", type=int, default=144, help="most video frames processed")
    parser.add_argument("--warmup", type=int, default=3, help="leading frames left out of the statistics")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    args = parser.parse_args()

    try:
        cfg = load_config(args.config)
    except ConfigError as exc:
        print("\n".join(exc.errors), file=sys.stderr)
        return 2
    report: dict[str, object] = {"cpu_count": os.cpu_count(), "load_avg": os.getloadavg()}
    try:
        for name, path, frames_of in (
            ("image", args.image, lambda p: _image_frames(p, args.repeat + args.warmup)),
            ("video", args.video, lambda p: _video_frames(p, args.frames)),
        ):
            frames = frames_of(path)
            if not frames:
                print(f"{name} {path}: nothing decoded", file=sys.stderr)
                return 2
            # one stage after the other, so that their times add up (bench measures them concurrent)
            pose = cfg.perception.pose.model_copy(update={"concurrent": False})
            pcfg = cfg.perception.model_copy(update={"pose": pose})
            with PerceptionPipeline.from_config(pcfg, cfg.proximity, RunMode.VIDEO, cfg.gestures) as pipeline:
                samples = _run(pipeline, SupervisorCore(cfg), frames)
            samples = {k: v[args.warmup:] for k, v in samples.items()}
            height, width = frames[0][0].image_bgr.shape[:2]
            report[name] = {"file": str(path), "size": f"{width}x{height}", "stages_ms": _table(samples)}
    except SupervisorError as exc:
        print(f"benchmark: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"CPU count {report['cpu_count']}, load average {report['load_avg']}")
    for name in ("image", "video"):
        entry = report[name]
        assert isinstance(entry, dict)
        _print(f"{name}: {entry['file']} ({entry['size']})", entry["stages_ms"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
