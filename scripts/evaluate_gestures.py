#!/usr/bin/env python3
"""Recognition on the three development sets: a thin caller of ``gesture-supervisor evaluate``.

Usage::

    .venv/bin/python scripts/evaluate_gestures.py [evaluate options: --json, --plot PNG, --cache DIR]

runs ``gesture-supervisor evaluate DATA/MANIFEST.csv EXTRA/MANIFEST.csv EXTRA2/MANIFEST.csv
--rotate-pointing --loso`` with ``DATA`` = ``$GESTURE_SUPERVISOR_DATA`` (default
``../shared/data``), ``EXTRA`` = ``$GESTURE_SUPERVISOR_DATA_EXTRA`` (default
``../shared/data-extra``) and ``EXTRA2`` = ``$GESTURE_SUPERVISOR_DATA_EXTRA_2`` (default
``../shared/data-extra-2``; each left out when missing), and
the models from ``../shared/models`` unless ``GESTURE_SUPERVISOR_HAND_MODEL`` /
``GESTURE_SUPERVISOR_POSE_MODEL`` are set. These are the figures in docs/recognition.md.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


def main(argv: list[str]) -> int:
    from supervisor.cli import main as cli  # noqa: PLC0415 - after the path set-up below

    data = Path(os.environ.get("GESTURE_SUPERVISOR_DATA", SHARED / "data"))
    extra = Path(os.environ.get("GESTURE_SUPERVISOR_DATA_EXTRA", SHARED / "data-extra"))
    extra_2 = Path(os.environ.get("GESTURE_SUPERVISOR_DATA_EXTRA_2", SHARED / "data-extra-2"))
    folders = (data, extra, extra_2)
    manifests = [str(d / "MANIFEST.csv") for d in folders if (d / "MANIFEST.csv").is_file()]
    if not manifests:
        print(f"evaluate_gestures: no MANIFEST.csv in {', '.join(map(str, folders))}", file=sys.stderr)
        return 2
    for env, name in (("GESTURE_SUPERVISOR_HAND_MODEL", "hand_landmarker.task"),
                      ("GESTURE_SUPERVISOR_POSE_MODEL", "pose_landmarker_lite.rebuilt.task")):
        if env not in os.environ and (SHARED / "models" / name).is_file():
            os.environ[env] = str(SHARED / "models" / name)
    return cli(["evaluate", *manifests, "--rotate-pointing", "--loso", *argv])


if __name__ == "__main__":
    if str(REPO) not in sys.path:  # run as a plain script from a checkout
        sys.path.insert(0, str(REPO))
    sys.exit(main(sys.argv[1:]))
