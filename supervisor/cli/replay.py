"""``gesture-supervisor replay VIDEO [--events FILE] [--annotate OUT.mp4]``: the whole pipeline offline.

Every frame of the video goes through perception → smoothing → classifier → the core
(``SupervisorCore``), with the frame's media time as ``now``, so a replay is repeatable. The
core boots latched (cause ``startup``) as the daemon does; ``--reset-at T`` (default ``0``,
repeatable, ``--reset-at none`` for no reset) sends an operator reset at the first frame at or
after ``T``. An ideal base integrates the commanded motion (as in ``simulate``) so that ``home``
can finish.

Output: the core's events as JSON lines in the ``simulate`` format (stdout, or ``--events
FILE``), ending with a ``summary`` line; ``--annotate OUT.mp4`` writes the video with landmarks,
gestures, directions, person distances, state and command drawn on it. A progress bar goes to
stderr (``--no-progress`` turns it off). A model failure on a frame is a ``perception_error``
fault for that frame (the core stops), not a crash. Exit 0 ok, 1 runtime failure, 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator
from contextlib import ExitStack
from typing import IO, TYPE_CHECKING

from supervisor.cli._help import add_command
from supervisor.cli._perception import add_config_argument, load_cli_config
from supervisor.errors import ModelError, ModelLoadError, SourceError

if TYPE_CHECKING:
    import cv2

    from supervisor.config.schema import SupervisorConfig
    from supervisor.perception.frames import FrameSource
    from supervisor.perception.pipeline import PerceptionPipeline


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(
        sub, "replay", "run a video through perception and the core, offline",
        examples=[
            "gesture-supervisor replay clip.mp4 --events events.jsonl",
            "gesture-supervisor replay clip.mp4 --annotate annotated.mp4 --reset-at 0 --reset-at 12.5",
        ],
    )  # fmt: skip
    parser.add_argument("video", metavar="VIDEO", help="video file")
    parser.add_argument("--events", metavar="FILE", default=None, help="write the JSON lines here")
    parser.add_argument("--annotate", metavar="OUT.mp4", default=None, help="write an annotated video")
    parser.add_argument(
        "--reset-at", action="append", default=None, metavar="T",
        help="send an operator reset at media time T seconds (default 0; 'none': never)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    add_config_argument(parser)
    parser.set_defaults(func=run)


class _Progress:
    """A one-line progress bar on stderr, redrawn at most every 1 %."""

    def __init__(self, total: int, enabled: bool, stream: IO[str] = sys.stderr) -> None:
        self._total = max(total, 0)
        self._enabled = enabled
        self._stream = stream
        self._shown = -1

    def update(self, done: int) -> None:
        if not self._enabled:
            return
        if self._total:
            percent = min(100, done * 100 // self._total)
            if percent == self._shown:
                return
            self._shown = percent
            bar = "#" * (percent // 4) + "." * (25 - percent // 4)
            self._stream.write(f"\rreplay [{bar}] {percent:3d}% frame {done}/{self._total}")
        else:
            self._stream.write(f"\rreplay frame {done}")
        self._stream.flush()

    def close(self) -> None:
        if self._enabled and self._shown >= 0:
            self._stream.write("\n")
            self._stream.flush()


def _reset_times(values: list[str] | None) -> list[float] | None:
    if values is None:
        return [0.0]
    if any(v.lower() == "none" for v in values):
        return []
    try:
        return sorted(float(v) for v in values)
    except ValueError:
        return None


def replay_events(
    source: FrameSource,
    pipeline: PerceptionPipeline,
    cfg: SupervisorConfig,
    reset_times: list[float],
    *,
    annotate_to: str | None = None,
    progress: _Progress | None = None,
) -> Iterator[dict[str, object]]:
    """Run every frame through the pipeline and a fresh core; yield the ``simulate`` JSON objects.

    Raises:
        SourceError: the annotated video cannot be written.
    """

    from supervisor.core.engine import SupervisorCore  # noqa: PLC0415
    from supervisor.perception.annotate import annotate  # noqa: PLC0415
    from supervisor.perception.pipeline import WAIT_FOR_OWN_POSE_S  # noqa: PLC0415
    from supervisor.vocabulary import CommandAction, Fault, MotionCommand, Pose2D, State, TickInputs  # noqa: PLC0415

    core = SupervisorCore(cfg)
    pose = Pose2D()
    command = MotionCommand(CommandAction.ESTOP)
    pending_resets = list(reset_times)
    counts = {"transition": 0, "command": 0}
    writer: cv2.VideoWriter | None = None
    last_t = 0.0
    frames = 0
    try:
        for frame in source:
            frames += 1
            t = frame.t_capture
            if command.action in (CommandAction.NAVIGATE, CommandAction.HOME):
                pose = pose.moved(command.linear * (t - last_t), command.angular * (t - last_t))
            last_t = t
            reset = bool(pending_resets) and t >= pending_resets[0]
            while pending_resets and t >= pending_resets[0]:
                pending_resets.pop(0)
            try:
                hold = core.state in (State.EXECUTING, State.HOME)
                result = pipeline.process(frame, hold=hold, pose_wait_s=WAIT_FOR_OWN_POSE_S)
                sample = result.sample
                assert sample is not None
                inputs = TickInputs(
                    evidence_t=sample.evidence_t, hand=sample.hand, persons=sample.persons,
                    persons_t=sample.persons_t, reset_requested=reset, odometry=pose,
                )
            except ModelError as exc:
                print(f"replay: frame {frame.index}: {exc}", file=sys.stderr)
                result = None
                inputs = TickInputs(
                    evidence_t=None, faults=frozenset({Fault.PERCEPTION_ERROR}),
                    reset_requested=reset, odometry=pose,
                )
            step = core.step(inputs, t)
            command = step.command
            for event in step.events:
                if event.kind in counts:
                    counts[event.kind] += 1
                yield event.as_dict()
            if annotate_to is not None and result is not None:
                image = annotate(frame.image_bgr, result, step.state, command)
                if writer is None:
                    fps = source.nominal_fps or 30.0
                    writer = _open_writer(annotate_to, image.shape[1], image.shape[0], fps)
                    if writer is None:
                        raise SourceError(f"annotated video {annotate_to}: cannot be written")
                writer.write(image)
            if progress is not None:
                progress.update(frames)
    finally:
        if writer is not None:
            writer.release()
    if frames == 0:
        raise SourceError(f"video file {getattr(source, 'name', '?')}: no frame could be decoded")
    yield {
        "kind": "summary",
        "final_state": core.state.value,
        "transitions": counts["transition"],
        "commands": counts["command"],
        "frames": frames,
        "causes": list(core.latched_causes),
        "pose": {"x": round(pose.x, 3), "y": round(pose.y, 3), "theta": round(pose.theta, 3)},
    }


def _open_writer(path: str, width: int, height: int, fps: float) -> cv2.VideoWriter | None:
    import cv2  # noqa: PLC0415

    fourcc = cv2.VideoWriter.fourcc(*"mp4v")
    writer = cv2.VideoWriter(path, fourcc, min(max(fps, 1.0), 120.0), (width, height))
    return writer if writer.isOpened() else None


def run(args: argparse.Namespace) -> int:
    from supervisor.perception.frames import SourceKind, SourceSpec, open_source  # noqa: PLC0415
    from supervisor.perception.landmarkers import RunMode  # noqa: PLC0415
    from supervisor.perception.pipeline import PerceptionPipeline  # noqa: PLC0415

    cfg = load_cli_config(args, "replay")
    if cfg is None:
        return 2
    resets = _reset_times(args.reset_at)
    if resets is None:
        print(f"replay: --reset-at: expected seconds or 'none', got {args.reset_at}", file=sys.stderr)
        return 2
    with ExitStack() as stack:
        try:
            pipeline = stack.enter_context(
                PerceptionPipeline.from_config(cfg.perception, cfg.proximity, RunMode.VIDEO, cfg.gestures)
            )
            source = stack.enter_context(
                open_source(SourceSpec(SourceKind.VIDEO, args.video), mirror=cfg.perception.mirror)
            )
            out: IO[str] = sys.stdout
            if args.events is not None:
                out = stack.enter_context(open(args.events, "w", encoding="utf-8"))
        except (ModelError, SourceError) as exc:
            print(f"replay: {exc}", file=sys.stderr)
            return 2
        except OSError as exc:
            print(f"replay: events file {args.events}: {exc.strerror or exc}", file=sys.stderr)
            return 2
        progress = _Progress(source.frame_count or 0, enabled=not args.no_progress)
        summary: dict[str, object] = {}
        try:
            for record in replay_events(
                source, pipeline, cfg, resets, annotate_to=args.annotate, progress=progress
            ):
                out.write(json.dumps(record) + "\n")
                out.flush()
                if record.get("kind") == "summary":
                    summary = record
        except SourceError as exc:
            progress.close()
            print(f"replay: {exc}", file=sys.stderr)
            return 2
        except ModelLoadError as exc:
            progress.close()
            print(f"replay: {exc}", file=sys.stderr)
            return 2
        progress.close()
    # one line for people (stdout when the events went to a file; beside the JSON lines otherwise)
    line = summary_line(summary, args.events, args.annotate)
    print(line, file=sys.stdout if args.events is not None else sys.stderr)
    return 0


def summary_line(summary: dict[str, object], events: str | None, annotated: str | None) -> str:
    """``replay: 650 frames, 12 transitions, 9 commands; final state idle (-), pose ...``."""
    pose = summary.get("pose") or {}
    assert isinstance(pose, dict)
    causes = summary.get("causes") or []
    assert isinstance(causes, list)
    where = [f"events in {events}" if events else "", f"annotated video {annotated}" if annotated else ""]
    return (f"replay: {summary.get('frames')} frames, {summary.get('transitions')} transitions, "
            f"{summary.get('commands')} commands; final state {summary.get('final_state')}"
            f" ({', '.join(map(str, causes)) or 'no latched cause'}),"
            f" pose x={pose.get('x')} m y={pose.get('y')} m"
            + "".join(f"; {w}" for w in where if w))  # fmt: skip
