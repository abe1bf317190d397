"""The camera evidence source: a frame source plus the perception pipeline, polled by the loop.

Two threads do the work so that the control tick never waits for a camera or a model:

* the :class:`~supervisor.perception.grabber.FrameGrabber` thread reads frames and keeps only the
  newest (a video file is paced to real time and re-timed onto ``time.monotonic()``);
* the perception thread takes the newest frame, runs
  :meth:`~supervisor.perception.pipeline.PerceptionPipeline.process` and publishes the sample.

:meth:`CameraEvidenceSource.poll` only copies the newest sample and adds faults:

* ``camera_stall``: no frame for ``perception.camera_timeout_s`` (device unplugged, stream
  frozen, video ended, read error);
* ``perception_error``: MediaPipe (or anything else in the pipeline) failed on the newest frame,
  or the perception thread died. It clears when a later frame succeeds; the core's latch decides
  what that means for the robot.

``evidence_t`` is the capture time on ``time.monotonic()``: the loop's ``now`` must come from
the same clock. The loop may call :meth:`CameraEvidenceSource.set_operator_hold` with ``True``
while it executes a command, so that the operator's hand is kept (see ``smoothing.tracking``).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

from supervisor.config.perception import DegradeConfig
from supervisor.config.proximity import SeparationConfig
from supervisor.config.schema import SupervisorConfig
from supervisor.perception.degrade import DegradeGovernor, DegradeReport
from supervisor.perception.frames import Frame, FrameSource, open_source
from supervisor.perception.grabber import FrameGrabber, GrabberHealth
from supervisor.perception.landmarkers import RunMode
from supervisor.perception.pipeline import PerceptionPipeline, PerceptionResult
from supervisor.vocabulary import EvidenceSample, Fault

_log = logging.getLogger(__name__)
_WAIT_S = 0.05  # perception thread: how long to wait for a frame before checking for stop


@dataclass(frozen=True, slots=True)
class CameraStats:
    """Counters for status and metrics."""

    frames: int  # frames the grabber received
    dropped: int  # frames never processed because a newer one arrived
    processed: int  # frames the pipeline finished
    errors: int  # frames the pipeline failed on
    last_timings_s: dict[str, float]  # per-stage seconds of the newest processed frame
    last_latency_s: float | None  # capture -> sample published, newest frame
    # wall time in the pipeline for the newest frame (the stages overlap: pose runs on its thread)
    last_perception_s: float | None = None
    degrade: DegradeReport | None = None  # what is shed because perception is behind the camera


class CameraEvidenceSource:
    """:class:`~supervisor.runtime.evidence.EvidenceSource` over a camera, stream or video file."""

    def __init__(
        self,
        source: FrameSource,
        pipeline: PerceptionPipeline,
        camera_timeout_s: float,
        *,
        clock: Callable[[], float] = time.monotonic,
        on_result: Callable[[PerceptionResult, float], None] | None = None,
        degrade: DegradeConfig | None = None,
        envelope_latency_s: float = SeparationConfig().pipeline_latency_s,
    ) -> None:
        """``on_result(result, published_at)`` is called on the perception thread after each
        published sample (``bench`` and the soak measure with it); it must be quick. ``degrade``
        (default: the defaults) governs what is shed when perception falls behind the camera,
        judged against ``envelope_latency_s`` unless it names a latency of its own."""
        self._clock = clock
        self._on_result = on_result
        self._grabber = FrameGrabber(source, camera_timeout_s, clock=clock)
        self._pipeline = pipeline
        self._governor = DegradeGovernor(
            degrade or DegradeConfig(), pipeline.optional_looks, envelope_latency_s
        )
        self._lock = threading.Lock()
        self._sample = EvidenceSample(evidence_t=None)
        self._error: str | None = None
        self._hold = False
        self._processed = 0
        self._errors = 0
        self._timings: dict[str, float] = {}
        self._latency: float | None = None
        self._perception_s: float | None = None
        # called on the perception thread with each processed frame and its result (the incident
        # recorder keeps the newest); each must return at once
        self.frame_taps: list[Callable[[Frame, PerceptionResult], None]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="perception", daemon=True)
        self._started = False

    @classmethod
    def open(cls, spec: str | None, cfg: SupervisorConfig) -> CameraEvidenceSource:
        """Resolve the models, open the source (``spec`` or ``perception.source``) and start.

        Setup-path. A live source is started at once; a file source at the first :meth:`poll`.

        Raises:
            SourceError: the device or file cannot be opened (the message names it).
            ModelError: a model is missing, fails its SHA-256 check, or cannot be loaded.
        """
        pcfg = cfg.perception
        pipeline = PerceptionPipeline.from_config(pcfg, cfg.proximity, RunMode.VIDEO, cfg.gestures)
        try:
            source = open_source(spec or pcfg.source, mirror=pcfg.mirror)
        except BaseException:
            pipeline.close()
            raise
        evidence = cls(
            source,
            pipeline,
            pcfg.camera_timeout_s,
            degrade=pcfg.degrade,
            envelope_latency_s=cfg.proximity.separation.pipeline_latency_s,
        )
        # A live camera starts now (its first frames take a while); a file starts at the first
        # poll, so the loop sees the video from its beginning even if it polls late.
        return evidence.start() if source.live else evidence

    def start(self) -> CameraEvidenceSource:
        """Start the grabber and perception threads (setup-path)."""
        if not self._started:
            self._started = True
            self._grabber.start()
            self._thread.start()
        return self

    def set_operator_hold(self, hold: bool) -> None:
        """Hint from the loop: ``True`` while executing, so the operator is not switched."""
        self._hold = hold

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                frame = self._grabber.next_frame(_WAIT_S)
                if frame is None and self._grabber.health().finished:
                    frame = self._grabber.next_frame(0.0)  # the last frame may have just landed
                    if frame is None:
                        break
                if frame is None:
                    continue
                started = self._clock()
                try:
                    result = self._pipeline.process(frame, hold=self._hold)
                except Exception as exc:  # a model failure is a fault, never a crash of the loop
                    _log.error("perception failed on frame %d: %s", frame.index, exc)
                    with self._lock:
                        self._error = str(exc)
                        self._errors += 1
                    continue
                assert result.sample is not None
                published = self._clock()
                self._govern(published, published - frame.t_capture)
                with self._lock:
                    self._sample = result.sample
                    self._error = None
                    self._processed += 1
                    self._timings = result.timings_s
                    self._latency = published - frame.t_capture
                    self._perception_s = published - started
                if self._on_result is not None:
                    self._on_result(result, published)
                self._tap(frame, result)
        except BaseException as exc:  # the thread must not die silently: poll() reports it
            _log.critical("perception thread died: %s", exc)
            with self._lock:
                self._error = f"perception thread died: {exc}"
            raise

    def _govern(self, published: float, latency_s: float) -> None:
        """Shed or restore work as the governor measures (perception thread)."""
        if not self._governor.observe(published, latency_s, self._grabber.health().frames):
            return
        report = self._governor.report()
        self._pipeline.set_plan(self._governor.plan())
        drop = "-" if report.drop_fraction is None else f"{100 * report.drop_fraction:.0f} %"
        p90 = "-" if report.latency_p90_ms is None else f"{report.latency_p90_ms:.0f} ms"
        _log.warning(
            "perception %s: level %d of %d, shed: %s (last window: %s of the camera's frames "
            "dropped, capture->evidence p90 %s)",
            "behind" if report.behind else "caught up", report.level, report.max_level,
            ", ".join(report.shed) or "nothing", drop, p90,
        )  # fmt: skip

    def _tap(self, frame: Frame, result: PerceptionResult) -> None:
        for tap in list(self.frame_taps):
            try:
                tap(frame, result)
            except Exception:  # a broken recorder loses its frames, never the evidence
                _log.exception("frame tap %r failed; removed", tap)
                self.frame_taps.remove(tap)

    def poll(self, now: float) -> EvidenceSample:
        """Newest sample with the current faults (tick-path: never blocks on I/O)."""
        if not self._started:
            self.start()
        health: GrabberHealth = self._grabber.health(now)
        with self._lock:
            sample, error = self._sample, self._error
            drained = not self._thread.is_alive() and self._started
        faults = set(sample.faults)
        if health.stalled:
            faults.add(Fault.CAMERA_STALL)
        if error is not None or (drained and not health.finished):
            faults.add(Fault.PERCEPTION_ERROR)
        return replace(sample, faults=frozenset(faults), finished=health.finished and drained)

    def stats(self) -> CameraStats:
        """Counters and the newest frame's stage timings (for status and metrics)."""
        health = self._grabber.health()
        with self._lock:
            return CameraStats(
                frames=health.frames,
                dropped=health.dropped,
                processed=self._processed,
                errors=self._errors,
                last_timings_s=dict(self._timings),
                last_latency_s=self._latency,
                last_perception_s=self._perception_s,
                degrade=self._governor.report(),
            )

    def close(self) -> None:
        """Stop both threads, release the source and the models. Safe to call twice."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self._grabber.close()
        if not self._thread.is_alive():
            self._pipeline.close()
