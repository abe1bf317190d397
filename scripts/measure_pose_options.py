#!/usr/bin/env python3
"""Cheaper pose, measured: num_poses, input downscaling, lite vs full, on the same frames.

Every variant is a real PoseLandmarker (VIDEO mode) fed the same frames, interleaved frame by
frame so that the shared machine's load falls on all alike. Per variant: milliseconds per frame
(p50/p99, the shrinking included) and how many frames it found fewer people in than the most any
variant found in that frame (the best estimate of "in view" without labels). A cheaper variant
is safe only with zero such frames.

    .venv/bin/python scripts/measure_pose_options.py VIDEO... [--frames 150] [--json]

Models: GESTURE_SUPERVISOR_POSE_MODEL (lite) and the full bundle beside it
(pose_landmarker_full*.task), or --lite / --full.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from supervisor.config.perception import PoseConfig  # noqa: E402
from supervisor.perception.frames import open_source  # noqa: E402
from supervisor.perception.landmarkers import PoseLandmarkerEdge, RunMode  # noqa: E402

# (name, bundle, num_poses, perception.pose.input_width_px)
VARIANTS = (
    ("lite, 4 poses, as is", "lite", 4, None),
    ("lite, 4 poses, 640 px", "lite", 4, 640),
    ("lite, 4 poses, 480 px", "lite", 4, 480),
    ("lite, 2 poses, as is", "lite", 2, None),
    ("lite, 1 pose, as is", "lite", 1, None),
    ("full, 4 poses, as is", "full", 4, None),
    ("full, 4 poses, 640 px", "full", 4, 640),
)


def _models(args: argparse.Namespace) -> dict[str, Path]:
    lite = args.lite or Path(os.environ.get("GESTURE_SUPERVISOR_POSE_MODEL", ""))
    full = args.full or next(iter(sorted(lite.parent.glob("pose_landmarker_full*.task"))), None)
    if not lite.is_file() or full is None or not full.is_file():
        raise SystemExit("measure_pose_options: set GESTURE_SUPERVISOR_POSE_MODEL (lite) or --lite/--full")
    return {"lite": lite, "full": full}


def measure(video: Path, models: dict[str, Path], frames: int) -> dict[str, object]:
    edges = [
        (name, PoseLandmarkerEdge(models[b], PoseConfig(num_poses=n, input_width_px=w), RunMode.VIDEO))
        for name, b, n, w in VARIANTS
    ]
    times: dict[str, list[float]] = {name: [] for name, _ in edges}
    counts: dict[str, list[int]] = {name: [] for name, _ in edges}
    try:
        with open_source(f"video:{video}") as source:
            for frame, _ in zip(source, range(frames), strict=False):
                for name, edge in edges:
                    start = time.perf_counter()
                    people = edge.detect(frame)
                    times[name].append(time.perf_counter() - start)
                    counts[name].append(len(people))
    finally:
        for _, edge in edges:
            edge.close()
    most = np.max(np.array([counts[name] for name in counts]), axis=0)
    out: dict[str, object] = {"video": str(video), "frames": int(most.size), "load_avg": os.getloadavg()[0]}
    for name in times:
        ms = np.array(times[name][3:]) * 1000.0
        found = np.array(counts[name])
        out[name] = {
            "p50_ms": round(float(np.percentile(ms, 50)), 1),
            "p99_ms": round(float(np.percentile(ms, 99)), 1),
            "people_mean": round(float(found.mean()), 2),
            "frames_with_fewer_people": int((found < most).sum()),
        }
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("videos", nargs="+", type=Path)
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--lite", type=Path, default=None)
    parser.add_argument("--full", type=Path, default=None)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    models = _models(args)
    results = [measure(v, models, args.frames) for v in args.videos]
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    for r in results:
        print(f"\n{r['video']}: {r['frames']} frames, load {r['load_avg']:.1f}")
        print(f"  {'variant':26} {'p50 ms':>7} {'p99 ms':>7} {'people':>7} {'fewer':>6}")
        for name, *_ in VARIANTS:
            v = r[name]
            assert isinstance(v, dict)
            print(f"  {name:26} {v['p50_ms']:7.1f} {v['p99_ms']:7.1f} {v['people_mean']:7.2f} "
                  f"{v['frames_with_fewer_people']:6d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
