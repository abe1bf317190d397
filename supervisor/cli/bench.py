"""``gesture-supervisor bench [--video V | --camera N] [--seconds S] [--json]``: size a computer.

Runs the perception path in several configurations, one after the other on the same source, and
prints a side-by-side table (see :mod:`supervisor.benchmarking.bench` for what each row and column
means). Without ``--video`` or ``--camera`` it plays the built-in 1280×720 clip. ``--json``
prints the same figures as one JSON object, which ``check-config FILE --bench JSON`` compares
with the configured latency budget. A progress bar goes to stderr.

Example: ``gesture-supervisor bench --video walk.mp4 --seconds 20 --json > bench.json``.
Exit codes: 0 measured, 2 bad input (config, source, models).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from supervisor.cli._help import add_command
from supervisor.cli._perception import add_config_argument, load_cli_config

if TYPE_CHECKING:
    from supervisor.benchmarking.bench import Percentiles, RowResult
    from supervisor.config.schema import SupervisorConfig
    from supervisor.perception.frames import FrameSource

_BAR_WIDTH = 30
_SIDE_BY_SIDE = ("hand", "pose", "sequential", "pipeline_all_pose", "pipeline")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(
        sub, "bench", "measure the perception path, configuration by configuration (frames/s, latency, CPU)",
        examples=[
            "gesture-supervisor bench                                  # the built-in 1280x720 clip",
            "gesture-supervisor bench --video walk.mp4 --seconds 20 --json > bench.json",
            "gesture-supervisor check-config my.yaml --bench bench.json   # is the latency budget enough?",
        ],
        exit_codes={0: "measured", 2: "bad input (config, source, models)"},
    )  # fmt: skip
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--video", metavar="V", type=Path, help="video file (looped when shorter than S)")
    source.add_argument("--camera", metavar="N", type=int, help="camera index")
    parser.add_argument(
        "--seconds", metavar="S", type=float, default=10.0, help="seconds per configuration (default 10)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    parser.add_argument(
        "--only", metavar="NAMES", default=None,
        help="comma-separated configurations: hand,pose,sequential,pipeline_all_pose,pipeline,loop",
    )
    parser.add_argument(
        "--paced", metavar="FPS", type=float, default=None,
        help="deliver the source at FPS frames/s like a camera (frames not taken in time are dropped) "
        "and run the daemon's loop on it: as configured (paced) and with pose on every frame "
        "(paced_all_pose); the report adds a 'paced' JSON object",
    )
    parser.add_argument(
        "--interval", metavar="S", type=float, default=None,
        help="loop: also record frames, drops, p99 and RSS every S seconds (soak runs)",
    )
    add_config_argument(parser)
    parser.set_defaults(func=run)


def machine() -> dict[str, object]:
    """What the figures were measured on."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            model = next((ln.split(":", 1)[1].strip() for ln in info if ln.startswith("model name")), model)
    except OSError:
        pass
    import mediapipe  # noqa: PLC0415

    return {
        "cpu": model,
        "cores": os.cpu_count(),
        "load_avg_1m": round(os.getloadavg()[0], 2),
        "python": platform.python_version(),
        "mediapipe": getattr(mediapipe, "__version__", "?"),
        "os": f"{platform.system()} {platform.release()}",
    }


class ProgressBar:
    """``[#####-----]  42% label`` on stderr: redrawn in place on a terminal, else a line per 10 %.

    One bar per phase: the side-by-side configurations (interleaved), then the full loop.
    """

    def __init__(self, labels: dict[str, str], stream: TextIO | None = None) -> None:
        self._labels = labels
        self._stream = sys.stderr if stream is None else stream
        self._tty = self._stream.isatty()
        self._shown: tuple[str, int] | None = None
        self._open = False

    def __call__(self, name: str, done: float) -> None:
        percent = int(100 * min(max(done, 0.0), 1.0))
        phase = "side by side" if name in _SIDE_BY_SIDE else "full loop"
        if self._shown is not None and self._shown[0] != phase:
            self.close()
        step = percent if self._tty else percent // 10 * 10
        shown = (phase, step)
        if shown == self._shown and self._open:
            return
        self._shown, self._open = shown, True
        filled = _BAR_WIDTH * percent // 100
        bar = "#" * filled + "-" * (_BAR_WIDTH - filled)
        line = f"[{bar}] {step:3d}% {phase}: {self._labels.get(name, name)}"
        self._stream.write(f"\r{line:<80}" if self._tty else line + "\n")
        self._stream.flush()

    def close(self) -> None:
        if self._tty and self._open:
            self._stream.write("\n")
            self._stream.flush()
        self._open = False


def _pair(p: Percentiles | None) -> str:
    return "—" if p is None else f"{p.p50_ms:.1f} / {p.p99_ms:.1f}"


def table(rows: list[RowResult]) -> str:
    """The side-by-side table (markdown, so docs/performance.md can show it as printed).

    CPU: of each core, the machine's (what the row left to anything else), then the process's
    own in cores (100 = one core busy).
    """
    header = (
        "| configuration | frames/s | capture→evidence p50/p99 ms | capture→person p50/p99 ms "
        "| not inference p50/p99 ms | capture→CAN p50/p99 ms | CPU per core % | process CPU % | RSS MiB |"
    )
    lines = [header, "|" + "---|" * 9]
    for r in rows:
        cores = " / ".join(f"{c:.0f}" for c in r.cpu_per_core) or "—"
        lines.append(
            f"| {r.label} | {r.frames_per_s:.1f} | {_pair(r.capture_to_evidence)} | "
            f"{_pair(r.capture_to_person)} | {_pair(r.non_inference)} | {_pair(r.capture_to_can)} | "
            f"{cores} | {r.cpu_percent:.0f} | {r.rss_mib:.0f} |"
        )
    return "\n".join(lines)


def ratios(rows: list[RowResult]) -> dict[str, float]:
    """The pipeline against the hand model alone, measured in the same run."""
    by = {r.name: r for r in rows}
    hand = by.get("hand")
    out: dict[str, float] = {}
    if hand is None or hand.capture_to_evidence is None:
        return out
    for name in ("pipeline_all_pose", "pipeline", "sequential"):
        row = by.get(name)
        if row is None or row.capture_to_evidence is None:
            continue
        out[f"{name}_throughput_vs_hand"] = row.frames_per_s / hand.frames_per_s
        out[f"{name}_p99_vs_hand"] = row.capture_to_evidence.p99_ms / hand.capture_to_evidence.p99_ms
    return out


def _paced(args: argparse.Namespace, seconds: float) -> tuple[str, Callable[[], FrameSource]]:
    """The source of :func:`_opener`, re-timed to ``--paced`` frames/s when given."""
    from supervisor.benchmarking.frame_sources import PacedSource  # noqa: PLC0415

    described, open_fn = _opener(args, seconds)
    fps = args.paced
    if fps is None:
        return described, open_fn

    def paced() -> FrameSource:
        return PacedSource(open_fn(), fps)

    return f"{described}, paced at {fps:g} frames/s", paced


def _opener(args: argparse.Namespace, seconds: float) -> tuple[str, Callable[[], FrameSource]]:
    from supervisor.benchmarking.frame_sources import BuiltinClip, LoopingSource  # noqa: PLC0415
    from supervisor.perception.frames import open_source  # noqa: PLC0415

    if args.camera is not None:
        spec = f"camera:{args.camera}"

        def camera() -> FrameSource:
            return open_source(spec)

        return spec, camera
    if args.video is not None:
        path = str(args.video)
        open_source(f"video:{path}").close()  # fail now, with the source's own message

        def video() -> FrameSource:
            return LoopingSource(lambda: open_source(f"video:{path}"))

        return f"video:{path}", video

    def clip() -> FrameSource:
        return LoopingSource(lambda: BuiltinClip(min(seconds, 10.0)))

    return "builtin clip (1280x720, 30 frames/s; no hands or people in it)", clip


def run(args: argparse.Namespace) -> int:
    cfg = load_cli_config(args, "bench")
    if cfg is None:
        return 2
    from supervisor.benchmarking.bench import (  # noqa: PLC0415
        CONFIGURATIONS,
        PACED,
        paced_config,
        paced_summary,
        rss_mib,
        run_full_loop,
        run_side_by_side,
    )  # fmt: skip
    from supervisor.errors import ModelError, SourceError  # noqa: PLC0415

    allowed = PACED if args.paced is not None else tuple(n for n in CONFIGURATIONS if n not in PACED)
    names = allowed if args.only is None else tuple(n.strip() for n in args.only.split(","))
    unknown = [n for n in names if n not in allowed]
    problem = None
    if unknown:
        problem = f"unknown configuration(s) {', '.join(unknown)} (configurations: {', '.join(allowed)})"
    elif args.seconds <= 0:
        problem = "--seconds must be > 0"
    elif args.paced is not None and not 1.0 <= args.paced <= 240.0:
        problem = "--paced must be between 1 and 240 frames/s"
    if problem:
        print(f"bench: {problem}", file=sys.stderr)
        return 2
    # the loop runs latched without an operator: its fault lines would only bury the progress bar
    logging.basicConfig(level=logging.ERROR, format="%(levelname)s %(name)s: %(message)s")
    bar = ProgressBar(CONFIGURATIONS)
    base_rss = rss_mib()
    try:
        described, open_fn = _paced(args, args.seconds)
        head = machine()
        side = tuple(n for n in names if n in _SIDE_BY_SIDE)
        rows = run_side_by_side(cfg, open_fn, args.seconds, side, progress=bar) if side else []
        for name in (n for n in names if n not in _SIDE_BY_SIDE):
            rows.append(run_full_loop(
                paced_config(cfg, name), open_fn, args.seconds, progress=bar, interval_s=args.interval,
                base_rss=base_rss, name=name,
            ))  # fmt: skip
    except (ModelError, SourceError) as exc:
        bar.close()
        print(f"bench: {exc}", file=sys.stderr)
        return 2
    bar.close()
    head["load_avg_1m_after"] = round(os.getloadavg()[0], 2)
    budget = {
        "pipeline_latency_s": cfg.proximity.separation.pipeline_latency_s,
        "pose_concurrent": cfg.perception.pose.concurrent,
        "pose_max_wait_s": cfg.perception.pose.max_wait_s,
        "num_poses": cfg.perception.pose.num_poses,
        "pose_variant": cfg.perception.models.pose_variant.value,
    }
    measured = ratios(rows)
    report: dict[str, Any] = {
        "machine": head, "source": described, "seconds_per_configuration": args.seconds,
        "config": budget, "rows": [r.as_dict() for r in rows], "ratios": measured,
    }
    for row in rows:
        if row.name in PACED:
            report[row.name] = paced_summary(row)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(
        f"{head['cpu']}, {head['cores']} cores, load {head['load_avg_1m']} → {head['load_avg_1m_after']}; "
        f"mediapipe {head['mediapipe']}; {described}; {args.seconds:g} s per configuration"
    )
    print(table(rows))
    if measured:
        print("against the hand model alone, same run (throughput: frames/s ratio; p99: capture→evidence):")
    for key, value in measured.items():
        print(f"  {key}: {value:.2f}")
    for name in PACED:
        if name in report:
            print(f"{name}: {json.dumps(report[name])}")
    print(verdict(cfg, report["rows"], args.config))
    return 0


def verdict(cfg: SupervisorConfig, rows: list[dict[str, Any]], config: Path | None) -> str:
    """The last line: does this computer keep the configured latency budget (check-config --bench)?"""
    from supervisor.cli.latency_budget import pick_row, row_warnings  # noqa: PLC0415

    picked = pick_row(rows)
    if picked is None:
        return "verdict: none (the latency budget is judged on the loop or pipeline row; run them too)"
    name, row = picked
    warnings = row_warnings(cfg, name, row, "this run")
    sep = cfg.proximity.separation
    where = f"{config or 'the default config'}"
    if not warnings:
        return (f"verdict: this computer keeps the latency budget of {where} (row {name}: p99 within "
                f"pipeline_latency_s {sep.pipeline_latency_s:g} s and one control period)")  # fmt: skip
    return f"verdict: TOO SLOW for the latency budget of {where}: " + "; ".join(m for _, m in warnings)
