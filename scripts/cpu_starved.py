#!/usr/bin/env python3
"""The daemon on a real clip with CPU hogs beside it: does it degrade instead of going stale, and
does it say that the CPU is the cause?

What runs: ``--hogs`` busy-loop processes (default 2, one per core here), then the real daemon
(``gesture-supervisor run --simulated-drives``, real MediaPipe) on a video made by looping the
shared walking clip (1280×720, 30 frames/s) for ``--seconds``. Every 0.5 s the script asks
``status`` over the control socket; every 5 s it asks for a ``reset``. It reports:

* the degrade levels seen and the time spent at each (``perception.degrade`` in status);
* the polls whose blocking causes include ``stale_evidence``, and how many of them came while
  perception was *not* at its floor (the governor should have shed more first);
* whether every refused reset blocked by stale evidence while perception was behind on a loaded
  machine (load ≥ cores) said "CPU short", and an example of what it said.

Exit 1 when, after the first ``--settle-s`` seconds, stale evidence held below the floor in more
than ``--max-stale-polls`` polls, or when a status lacked the degrade report, or a refused reset
blocked by stale evidence on a CPU-short machine did not name the CPU.

    .venv/bin/python scripts/cpu_starved.py --seconds 60 --json     # the figures in the closing note
    .venv/bin/python scripts/cpu_starved.py --seconds 60 --no-shed  # the same without shedding
    .venv/bin/python scripts/cpu_starved.py --seconds 20 --settle-s 8   # the test suite's short run

The models come from GESTURE_SUPERVISOR_HAND_MODEL / _POSE_MODEL, the clip from
GESTURE_SUPERVISOR_DATA (``people/assemblyai__video__walking.mp4``) or ``--video``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from supervisor.daemon.control_socket import request  # noqa: E402
from supervisor.errors import ControlSocketError  # noqa: E402

CLIP = "people/assemblyai__video__walking.mp4"
POLL_S = 0.5
RESET_EVERY_S = 5.0


def looped_video(source: Path, seconds: float, out: Path) -> Path:
    """``source`` played over and over into ``out`` until it lasts ``seconds``."""
    import cv2  # noqa: PLC0415

    capture = cv2.VideoCapture(str(source))
    fps = capture.get(cv2.CAP_PROP_FPS) or 30.0
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(image)
    capture.release()
    if not frames:
        raise SystemExit(f"cpu_starved: no frames in {source}")
    height, width = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
    for i in range(round(seconds * fps)):
        writer.write(frames[i % len(frames)])
    writer.release()
    return out


def write_config(work: Path, *, shed: bool) -> Path:
    config = work / "config.yaml"
    config.write_text(
        f"""can: {{interface: virtual, channel: cpu-starved-{os.getpid()}}}
daemon:
  socket: {{path: {work / "control.sock"}}}
  metrics: {{port: 0}}
  journal: {{dir: {work / "journal"}}}
recorder: {{dir: {work / "incidents"}}}
perception: {{degrade: {{enabled: {"true" if shed else "false"}}}}}
""",
        encoding="utf-8",
    )
    return config


def ask(socket: Path, cmd: str) -> dict[str, Any] | None:
    try:
        return request(socket, {"cmd": cmd}, timeout_s=5.0)
    except ControlSocketError:
        return None


def observe(socket: Path, seconds: float, settle_s: float) -> dict[str, Any]:
    """Poll status and ask for resets for ``seconds``; what was seen."""
    polls: list[dict[str, Any]] = []
    resets: list[dict[str, Any]] = []
    start = time.monotonic()
    next_reset = start + RESET_EVERY_S
    while (now := time.monotonic()) - start < seconds:
        status = ask(socket, "status")
        if status is not None and status.get("ok"):
            perception = status.get("perception") or {}
            degrade = perception.get("degrade")
            polls.append({
                "t_s": round(now - start, 1), "state": status.get("state"),
                "blocking": status.get("blocking") or [], "why": status.get("why") or [],
                "degrade": degrade, "load_1m": perception.get("load_1m"), "cores": perception.get("cores"),
            })  # fmt: skip
        if now >= next_reset:
            next_reset += RESET_EVERY_S
            reply = ask(socket, "reset")
            if reply is not None:
                verdict = {k: reply.get(k) for k in ("result", "reason", "blocking", "why")}
                perception = (ask(socket, "status") or {}).get("perception")
                resets.append({"t_s": round(now - start, 1), **verdict, "perception": perception})
        time.sleep(POLL_S)
    return judge(polls, resets, settle_s)


def judge(polls: list[dict[str, Any]], resets: list[dict[str, Any]], settle_s: float) -> dict[str, Any]:
    levels: Counter[int] = Counter()
    stale_polls, stale_below_floor, missing = 0, 0, 0
    for poll in polls:
        degrade = poll["degrade"]
        if degrade is None:
            missing += 1
            continue
        levels[degrade["level"]] += 1
        if poll["t_s"] >= settle_s and "stale_evidence" in poll["blocking"]:
            stale_polls += 1
            stale_below_floor += 0 if degrade.get("at_floor") else 1
    cpu_named, cpu_unnamed, example = 0, 0, None
    for reset in resets:
        perception = reset.get("perception") or {}
        degrade = perception.get("degrade") or {}
        short = (perception.get("load_1m") or 0) >= (perception.get("cores") or 1)
        stale = reset.get("result") == "refused" and "stale_evidence" in (reset.get("blocking") or [])
        if stale and degrade.get("behind") and short:
            said = " ".join(reset.get("why") or [])
            if "CPU short" in said:
                cpu_named += 1
                example = example or said
            else:
                cpu_unnamed += 1
    return {
        "polls": len(polls), "polls_without_degrade_report": missing,
        "seconds_at_level": {str(k): round(v * POLL_S, 1) for k, v in sorted(levels.items())},
        "max_level": max(levels, default=0),
        "max_level_possible": max((p["degrade"]["max_level"] for p in polls if p["degrade"]), default=0),
        "polls_after_settle": sum(p["t_s"] >= settle_s for p in polls),
        "stale_polls_after_settle": stale_polls, "stale_polls_below_floor": stale_below_floor,
        "resets": len(resets), "resets_accepted": sum(r.get("result") == "accepted" for r in resets),
        "refused_stale_cpu_named": cpu_named, "refused_stale_cpu_not_named": cpu_unnamed,
        "example_refusal": example,
        "refusals": [(r["t_s"], r.get("why") or r.get("reason")) for r in resets
                     if r.get("result") == "refused"][:6],
        "last_status_why": polls[-1]["why"] if polls else None,
        "load_1m_last": polls[-1]["load_1m"] if polls else None,
    }  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="how long the daemon is watched")
    parser.add_argument("--hogs", type=int, default=2, help="busy-loop processes beside the daemon")
    parser.add_argument("--video", type=Path, default=None, help="clip to loop (default: walking clip)")
    parser.add_argument("--settle-s", type=float, default=10.0, help="start-up and first shedding")
    parser.add_argument("--max-stale-polls", type=int, default=2, help="stale below the floor tolerated")
    parser.add_argument("--no-shed", action="store_true",
                        help="perception.degrade.enabled false: judged and reported, nothing shed")
    parser.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    args = parser.parse_args()
    data = Path(os.environ.get("GESTURE_SUPERVISOR_DATA", REPO.parent / "shared" / "data"))
    clip = args.video or data / CLIP
    with tempfile.TemporaryDirectory(prefix="cpu-starved-") as tmp:
        work = Path(tmp)
        video = looped_video(clip, args.seconds + 30.0, work / "clip.mp4")  # + start-up
        config = write_config(work, shed=not args.no_shed)
        hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.hogs)]
        log = open(work / "daemon.log", "wb")  # noqa: SIM115 - closed in finally
        daemon = subprocess.Popen(
            [sys.executable, "-m", "supervisor", "run", "--config", str(config), "--source", f"video:{video}",
             "--simulated-drives"],
            stdout=log, stderr=subprocess.STDOUT, cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)},
        )  # fmt: skip
        socket = work / "control.sock"
        try:
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline and daemon.poll() is None:
                status = ask(socket, "status")
                if status is not None and "rates" in status:
                    break
                time.sleep(0.2)
            else:
                log.close()
                print((work / "daemon.log").read_text(errors="replace")[-3000:], file=sys.stderr)
                raise SystemExit("cpu_starved: the daemon did not start")
            figures = observe(socket, args.seconds, args.settle_s)
        finally:
            daemon.send_signal(signal.SIGTERM)
            try:
                daemon.wait(20)
            except subprocess.TimeoutExpired:
                daemon.kill()
            for hog in hogs:
                hog.kill()
                hog.wait()
            log.close()
        figures.update(seconds=args.seconds, hogs=args.hogs, cores=os.cpu_count(), shed=not args.no_shed)
        failures = []
        if figures["polls_without_degrade_report"]:
            failures.append("a status without the degrade report")
        if figures["stale_polls_below_floor"] > args.max_stale_polls:
            failures.append(f"stale evidence below the floor in {figures['stale_polls_below_floor']} polls")
        if figures["refused_stale_cpu_not_named"]:
            failures.append("a refused reset blocked by stale evidence, CPU short, did not name the CPU")
        figures["failures"] = failures
        print(json.dumps(figures, indent=None if args.json else 2))
        return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
