"""``bench``: the perception path measured configuration by configuration, in one run.

Every configuration plays the same source from its first frame (a file or the built-in clip is
looped when ``seconds`` outlasts it; a camera gives each configuration its own live frames):

=====================  ==========================================================================
``hand``               HandLandmarker alone, every frame
``pose``               PoseLandmarker alone, every frame
``sequential``         the pipeline with hands, then pose, on one thread (``pose.concurrent: false``)
``pipeline_all_pose``  the concurrent pipeline waiting for every frame's own pose
``pipeline``           the pipeline as configured (``pose.max_wait_s``: pose may lag a frame)
``loop``               the daemon's path: grabber paced at the source's rate → perception thread →
                       control loop → CAN frames on python-can's ``virtual`` bus, two simulated drives
=====================  ==========================================================================

The first five take frames as fast as they can (a reader thread decodes ahead), in one-second
turns one after the other: frames/s is their capacity, and capture is the moment a frame is
handed to them. ``loop`` gets frames at the source's own rate, like a camera, so its frames/s
is at most that rate. Per configuration:
frames/s; capture→evidence p50/p99 (hands); capture→person evidence (the age of the persons in
the sample: pose may come from an earlier frame); the time outside model inference on the
frame's critical path; capture→first CAN frame that reflects it (``loop``); CPU % of the
process (100 = one core) and resident memory after the configuration ran.
"""

from __future__ import annotations

import logging
import math
import os
import queue
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from supervisor.config.schema import SupervisorConfig
from supervisor.perception.frames import Frame, FrameSource
from supervisor.perception.landmarkers import HandLandmarkerEdge, PoseLandmarkerEdge, RunMode
from supervisor.perception.models import ModelKind, resolve_model
from supervisor.perception.pipeline import WAIT_FOR_OWN_POSE_S, PerceptionPipeline, PerceptionResult

_log = logging.getLogger(__name__)

CONFIGURATIONS: dict[str, str] = {
    "hand": "hand model alone",
    "pose": "pose model alone",
    "sequential": "hand + pose in sequence",
    "pipeline_all_pose": "pipeline, pose every frame",
    "pipeline": "pipeline as configured",
    "loop": "full loop to CAN (virtual bus)",
    "paced": "camera-paced loop as configured",
    "paced_all_pose": "camera-paced loop, pose every frame",
}
#: The rows of ``bench --paced``: the daemon's loop on a source paced like a camera.
PACED = ("paced", "paced_all_pose")
_WARMUP_FRAMES = 3  # left out of the statistics: the trackers' first detections
Progress = Callable[[str, float], None]  # (configuration running now, fraction of the run done)


@dataclass(frozen=True, slots=True)
class Percentiles:
    p50_ms: float
    p99_ms: float

    @classmethod
    def of(cls, seconds: list[float]) -> Percentiles | None:
        if not seconds:
            return None
        values = np.asarray(seconds, dtype=float) * 1000.0
        return cls(float(np.percentile(values, 50)), float(np.percentile(values, 99)))


@dataclass(frozen=True, slots=True)
class RowResult:
    """One configuration's figures."""

    name: str
    label: str
    frames: int
    seconds: float
    frames_per_s: float
    capture_to_evidence: Percentiles | None
    capture_to_person: Percentiles | None
    non_inference: Percentiles | None
    capture_to_can: Percentiles | None
    cpu_percent: float
    rss_mib: float
    dropped: int | None = None  # frames the grabber replaced before perception took them (loop)
    pose_frames: int | None = None  # frames that got their own pose result
    series: tuple[dict[str, float], ...] = ()  # loop: one entry per interval (see run_full_loop)
    cpu_per_core: tuple[float, ...] = ()  # the machine's busy % of each core while the row ran
    frames_in: int | None = None  # loop: frames the camera (paced source) delivered
    pose_reads: int | None = None  # loop: frames the pose model read (its own or not waited for)
    degrade: dict[str, object] | None = None  # loop: the degrade governor's report at the end

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


@dataclass(slots=True)
class _Collector:
    """Per-frame timings of one configuration (``add`` from any one thread)."""

    latency: list[float] = field(default_factory=list)
    person_age: list[float] = field(default_factory=list)
    non_inference: list[float] = field(default_factory=list)
    can: list[float] = field(default_factory=list)
    pose_frames: int = 0
    seen: int = 0
    since: float = -math.inf  # persons seen before this (an earlier slice) are not counted

    def add(
        self, latency: float, person_age: float | None = None, non_inference: float | None = None
    ) -> None:
        self.seen += 1
        if self.seen <= _WARMUP_FRAMES:
            return
        self.latency.append(latency)
        if person_age is not None:
            self.person_age.append(person_age)
        if non_inference is not None:
            self.non_inference.append(non_inference)


def rss_mib() -> float:
    """Resident set size of this process now (Linux ``/proc``; 0 elsewhere)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as statm:
            pages = int(statm.read().split()[1])
    except (OSError, ValueError, IndexError):
        return 0.0
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


class FrameFeed:
    """Frames from ``source`` decoded ahead on a thread (at most ``depth`` waiting), re-stamped
    with the moment they are taken when the source is a file (it has no capture time of its own)."""

    def __init__(self, source: FrameSource, depth: int = 4) -> None:
        self._source = source
        self._queue: queue.Queue[Frame | None] = queue.Queue(maxsize=depth)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name="bench-feed", daemon=True)
        self._thread.start()

    def _read(self) -> None:
        try:
            while not self._stop.is_set():
                frame = self._source.read()
                while not self._stop.is_set():
                    try:
                        self._queue.put(frame, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if frame is None:
                    return
        except Exception as exc:  # the run ends; the caller sees no more frames
            _log.error("bench source %s failed: %s", self._source.name, exc)
            self._queue.put(None)

    def take(self) -> Frame | None:
        frame = self._queue.get()
        if frame is None or self._source.live:
            return frame
        return replace(frame, t_capture=time.monotonic())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._source.close()


def core_times() -> list[tuple[int, int]]:
    """(busy, total) jiffies of each core since boot (Linux ``/proc/stat``; empty elsewhere)."""
    try:
        with open("/proc/stat", encoding="ascii") as stat:
            rows = [line.split() for line in stat if line.startswith("cpu") and line[3].isdigit()]
    except (OSError, IndexError):
        return []
    times = []
    for row in rows:
        values = [int(v) for v in row[1:]]
        idle = values[3] + (values[4] if len(values) > 4 else 0)  # idle + iowait
        times.append((sum(values) - idle, sum(values)))
    return times


@dataclass(slots=True)
class _Usage:
    """Wall and CPU seconds a configuration used, summed over its slices, and the machine's
    busy jiffies per core over the same slices."""

    seconds: float = 0.0
    cpu_s: float = 0.0
    frames: int = 0
    core_busy: list[int] = field(default_factory=list)
    core_total: list[int] = field(default_factory=list)

    @property
    def cpu_percent(self) -> float:
        return 100.0 * self.cpu_s / self.seconds if self.seconds > 0 else 0.0

    @property
    def cpu_per_core(self) -> tuple[float, ...]:
        pairs = zip(self.core_busy, self.core_total, strict=True)
        return tuple(100.0 * busy / total if total else 0.0 for busy, total in pairs)

    def add_cores(self, before: list[tuple[int, int]], after: list[tuple[int, int]]) -> None:
        if len(before) != len(after):
            return
        if not self.core_busy:
            self.core_busy, self.core_total = [0] * len(after), [0] * len(after)
        for i, ((b0, t0), (b1, t1)) in enumerate(zip(before, after, strict=True)):
            self.core_busy[i] += b1 - b0
            self.core_total[i] += t1 - t0


@contextmanager
def _metered(usage: _Usage) -> Iterator[None]:
    cpu0, t0, cores0 = time.process_time(), time.monotonic(), core_times()
    try:
        yield
    finally:
        usage.seconds += time.monotonic() - t0
        usage.cpu_s += time.process_time() - cpu0
        usage.add_cores(cores0, core_times())


def _row(name: str, c: _Collector, usage: _Usage, rss: float, **extra: object) -> RowResult:
    return RowResult(
        name=name,
        label=CONFIGURATIONS[name],
        frames=usage.frames,
        seconds=usage.seconds,
        frames_per_s=usage.frames / usage.seconds if usage.seconds > 0 else 0.0,
        capture_to_evidence=Percentiles.of(c.latency),
        capture_to_person=Percentiles.of(c.person_age),
        non_inference=Percentiles.of(c.non_inference),
        capture_to_can=Percentiles.of(c.can),
        cpu_percent=usage.cpu_percent,
        rss_mib=rss,
        cpu_per_core=tuple(round(c, 1) for c in usage.cpu_per_core),
        **extra,  # type: ignore[arg-type]
    )


class _Runner:
    """One as-fast-as-possible configuration: its models, its own feed of the source, its figures."""

    def __init__(self, name: str, step: Callable[[Frame, _Collector], None], close: Callable[[], None],
                 feed: FrameFeed, rss_added: float) -> None:
        self.name = name
        self.step = step
        self.close_models = close
        self.feed = feed
        self.rss_added = rss_added
        self.collector = _Collector()
        self.usage = _Usage()
        self.ended = False

    def run_for(self, seconds: float, progress: Callable[[float], None]) -> None:
        """Frames back to back for ``seconds`` (or until the source ends)."""
        with _metered(self.usage):
            start = self.collector.since = time.monotonic()
            while not self.ended and (elapsed := time.monotonic() - start) < seconds:
                frame = self.feed.take()
                if frame is None:
                    self.ended = True
                    break
                self.step(frame, self.collector)
                self.usage.frames += 1
                progress(elapsed / seconds)

    def close(self) -> None:
        self.feed.close()
        self.close_models()


def _record_pipeline(result: PerceptionResult, done: float, t_capture: float, c: _Collector,
                     *, critical_path: bool = True) -> None:
    timings = result.timings_s
    latency = done - t_capture
    if result.pose_frame_index == result.frame_index:
        c.pose_frames += 1
    non_inference = None
    if critical_path:
        # inference on the frame's path: the hand call, the second and zoom-out looks' hand calls, and
        # inline the pose call or, concurrent, the wait for the pose thread; the rest (hand-off,
        # ranging, smoothing, classifier) is ours
        inference = sum(timings.get(k, 0.0) for k in ("hand", "second_look", "zoom_out", "close_up", "far"))
        inference += timings.get("pose_wait", timings.get("pose", 0.0))
        non_inference = max(0.0, latency - inference)
    # -inf: no pose result yet; before `since`: from this configuration's previous slice
    fresh = math.isfinite(result.persons_t) and result.persons_t >= c.since
    person_age = done - result.persons_t if fresh else None
    c.add(latency, person_age, non_inference)


def _with_pose(cfg: SupervisorConfig, **changes: object) -> SupervisorConfig:
    pose = cfg.perception.pose.model_copy(update=changes)
    perception = cfg.perception.model_copy(update={"pose": pose})
    return cfg.model_copy(update={"perception": perception})


def _build_runner(name: str, cfg: SupervisorConfig, open_source: Callable[[], FrameSource]) -> _Runner:
    before = rss_mib()
    step: Callable[[Frame, _Collector], None]
    if name in ("hand", "pose"):
        kind = ModelKind.HAND if name == "hand" else ModelKind.POSE
        path = resolve_model(kind, cfg.perception.models).path
        edge: HandLandmarkerEdge | PoseLandmarkerEdge = (
            HandLandmarkerEdge(path, cfg.perception.hands, RunMode.VIDEO)
            if kind is ModelKind.HAND
            else PoseLandmarkerEdge(path, cfg.perception.pose, RunMode.VIDEO)
        )

        def step_model(frame: Frame, c: _Collector) -> None:
            edge.detect(frame)
            c.add(time.monotonic() - frame.t_capture)

        step, close = step_model, edge.close
    else:
        wait: float | None = None
        if name == "sequential":
            cfg = _with_pose(cfg, concurrent=False)
        elif name == "pipeline_all_pose":
            cfg = _with_pose(cfg, concurrent=True)
            wait = WAIT_FOR_OWN_POSE_S
        pipeline = PerceptionPipeline.from_config(cfg.perception, cfg.proximity, RunMode.VIDEO, cfg.gestures)

        def step_pipeline(frame: Frame, c: _Collector) -> None:
            result = pipeline.process(frame, pose_wait_s=wait)
            _record_pipeline(result, time.monotonic(), frame.t_capture, c)

        step, close = step_pipeline, pipeline.close
    try:
        feed = FrameFeed(open_source())
    except BaseException:
        close()
        raise
    return _Runner(name, step, close, feed, rss_mib() - before)


def run_side_by_side(
    cfg: SupervisorConfig,
    open_source: Callable[[], FrameSource],
    seconds: float,
    names: tuple[str, ...],
    *,
    progress: Progress,
    turn_s: float = 1.0,
) -> list[RowResult]:
    """The as-fast-as-possible configurations, interleaved in turns of about ``turn_s`` each, so
    that a change in the machine's load (it may be shared) falls on all of them alike. (Frame by
    frame would be finer still, but a pose that lags would then age by the other rows' time.)

    RSS of a row: the process before any model was loaded plus what that configuration's models
    added when they were loaded, i.e. a process running only that configuration.

    Raises:
        ModelError: a model is missing or cannot be loaded.
        SourceError: the source cannot be opened.
    """
    base = rss_mib()
    runners: list[_Runner] = []
    try:
        for name in names:
            runners.append(_build_runner(name, cfg, open_source))
        turns = max(1, round(seconds / turn_s))
        slices = turns * len(runners)
        for turn in range(turns):
            for i, runner in enumerate(runners):
                done_before = turn * len(runners) + i

                def report(done: float, name: str = runner.name, before: int = done_before) -> None:
                    progress(name, (before + done) / slices)

                runner.run_for(seconds / turns, report)
        return [
            _row(r.name, r.collector, r.usage, base + r.rss_added, pose_frames=r.collector.pose_frames)
            for r in runners
        ]
    finally:
        for runner in runners:
            runner.close()


class _CanTimer:
    """Bus tap + loop observer: for each new evidence, the time to the first frame sent in the
    tick that first decided on it (every tick sends both drives' RPDO)."""

    def __init__(self, collector: _Collector) -> None:
        self._c = collector
        self._first_tx: float | None = None  # first frame sent in the current tick
        self._last_evidence_t: float | None = None

    def on_message_received(self, msg: object) -> None:
        if not getattr(msg, "is_rx", False) and self._first_tx is None:
            self._first_tx = time.monotonic()

    def on_tick(self, record: object) -> None:
        sent, self._first_tx = self._first_tx, None
        t = getattr(getattr(record, "sample", None), "evidence_t", None)
        if t is None or t == self._last_evidence_t or sent is None:
            return
        self._last_evidence_t = t
        self._c.can.append(sent - t)


def paced_config(cfg: SupervisorConfig, name: str) -> SupervisorConfig:
    """``paced`` is the config as given; ``paced_all_pose`` waits for every frame's own pose and
    sheds nothing (the pipeline before degrade levels, for comparison)."""
    if name != "paced_all_pose":
        return cfg
    cfg = _with_pose(cfg, concurrent=True, max_wait_s=1.0)
    degrade = cfg.perception.degrade.model_copy(update={"enabled": False})
    return cfg.model_copy(update={"perception": cfg.perception.model_copy(update={"degrade": degrade})})


def _p99(p: Percentiles | None) -> float | None:
    return None if p is None else round(p.p99_ms, 1)


def paced_summary(row: RowResult) -> dict[str, object]:
    """The ``paced`` JSON object of one camera-paced row."""
    frames_in = row.frames_in or 0
    return {
        "fps_in": round(frames_in / row.seconds, 2) if row.seconds > 0 else 0.0,
        "frames_in": frames_in,
        "hands_frames": row.frames,
        "hands_fraction": round(row.frames / frames_in, 3) if frames_in else None,
        "pose_frames": row.pose_reads,
        "pose_fraction": round((row.pose_reads or 0) / frames_in, 3) if frames_in else None,
        "dropped": row.dropped,
        "capture_to_evidence_p99_ms": _p99(row.capture_to_evidence),
        "capture_to_person_p99_ms": _p99(row.capture_to_person),
        "capture_to_can_p99_ms": _p99(row.capture_to_can),
        "cpu_per_core_percent": list(row.cpu_per_core),
        "process_cpu_percent": round(row.cpu_percent, 1),
        "degrade": row.degrade,
    }  # fmt: skip


def run_full_loop(
    cfg: SupervisorConfig,
    open_source: Callable[[], FrameSource],
    seconds: float,
    *,
    progress: Progress,
    interval_s: float | None = None,
    base_rss: float | None = None,
    name: str = "loop",
) -> RowResult:
    """``loop``: grabber → perception thread → control loop → virtual CAN bus with simulated drives.

    ``name`` labels the row (``paced``, ``paced_all_pose``: the caller paced the source and, for
    the latter, changed the config with :func:`paced_config`).

    With ``interval_s`` (the soak), ``series`` has one entry per interval: elapsed seconds, frames
    processed and dropped so far, capture→evidence p99 and CPU ms per frame over the interval,
    the machine's load average, RSS, threads. RSS of
    the row: ``base_rss`` (default: now) plus what the loop added.
    """
    base_rss = rss_mib() if base_rss is None else base_rss
    import can  # noqa: PLC0415 - heavy, only this configuration needs it

    from supervisor.actuation.drive_bus import DriveBus  # noqa: PLC0415
    from supervisor.actuation.simulated_drives import simulated_drives  # noqa: PLC0415
    from supervisor.actuation.supervisor_frames import load_codec  # noqa: PLC0415
    from supervisor.runtime.camera_source import CameraEvidenceSource  # noqa: PLC0415
    from supervisor.runtime.control_loop import ControlLoop, TickRecord  # noqa: PLC0415

    channel = f"gesture-bench-{os.getpid()}"
    can_cfg = cfg.can.model_copy(update={"interface": "virtual", "channel": channel})
    cfg = cfg.model_copy(update={"can": can_cfg})
    codec = load_codec(cfg.can)
    collector = _Collector()
    lock = threading.Lock()

    def on_result(result: PerceptionResult, published: float) -> None:
        with lock:  # capture is the grabber's: waiting for the perception thread is on the path
            _record_pipeline(result, published, result.t_capture, collector, critical_path=False)

    before = rss_mib()
    pipeline = PerceptionPipeline.from_config(cfg.perception, cfg.proximity, RunMode.VIDEO, cfg.gestures)
    evidence = CameraEvidenceSource(
        open_source(),
        pipeline,
        cfg.perception.camera_timeout_s,
        on_result=on_result,
        degrade=cfg.perception.degrade,
        envelope_latency_s=cfg.proximity.separation.pipeline_latency_s,
    )
    sims = simulated_drives(cfg.can)
    timer = _CanTimer(collector)

    class _StepSims:
        def on_tick(self, record: TickRecord) -> None:
            sims.step(record.now)
            timer.on_tick(record)

    drives = DriveBus(cfg.can, can.Bus(interface="virtual", channel=channel), codec, taps=[timer])
    drives.configure_drives((cfg.control.max_linear_mps, cfg.control.max_angular_radps))  # as run does
    loop = ControlLoop(cfg, evidence, drives, observers=[_StepSims()], stop_when_source_finished=False)
    runner = threading.Thread(target=lambda: loop.run(install_signal_handlers=False), name="bench-loop")
    series: list[dict[str, float]] = []
    usage = _Usage()
    try:
        with _metered(usage):
            runner.start()
            start = time.monotonic()
            next_mark, marked = interval_s, 0
            cpu_mark, processed_mark = time.process_time(), 0
            while (elapsed := time.monotonic() - start) < seconds and runner.is_alive():
                progress(name, elapsed / seconds)
                time.sleep(0.1)
                if next_mark is not None and interval_s is not None and elapsed >= next_mark:
                    next_mark += interval_s
                    with lock:
                        recent, marked = collector.latency[marked:], len(collector.latency)
                    stats = evidence.stats()
                    p99 = Percentiles.of(recent)
                    # CPU per frame tells a slower pipeline from a busier machine (the load)
                    cpu_now, frames_now = time.process_time(), stats.processed - processed_mark
                    cpu_per_frame = (cpu_now - cpu_mark) / frames_now * 1000 if frames_now else math.nan
                    cpu_mark, processed_mark = cpu_now, stats.processed
                    series.append({
                        "t_s": round(elapsed, 1), "processed": stats.processed, "dropped": stats.dropped,
                        "evidence_p99_ms": round(p99.p99_ms, 1) if p99 else math.nan,
                        "cpu_ms_per_frame": round(cpu_per_frame, 1), "load_1m": round(os.getloadavg()[0], 1),
                        "rss_mib": round(rss_mib(), 1), "threads": threading.active_count(),
                    })
            loop.request_stop("bench finished")
            runner.join(10.0)
        rss = rss_mib()
    finally:
        loop.close()
        sims.close()
    stats = evidence.stats()
    usage.frames = stats.processed
    worker = pipeline.pose_worker_stats()
    return _row(
        name, collector, usage, base_rss + rss - before, dropped=stats.dropped,
        pose_frames=collector.pose_frames, series=tuple(series), frames_in=stats.frames,
        pose_reads=None if worker is None else worker.done,
        degrade=None if stats.degrade is None else stats.degrade.as_dict(),
    )  # fmt: skip
