"""Put the incident recorder and the live view on a loop (``run`` and ``demo``)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from supervisor.recording.capture import Capture, Sink
from supervisor.recording.live_view import LiveView
from supervisor.recording.recorder import IncidentRecorder

if TYPE_CHECKING:
    from supervisor.config.schema import SupervisorConfig
    from supervisor.runtime.control_loop import ControlLoop

log = logging.getLogger(__name__)


@dataclass(slots=True)
class Recording:
    """What :func:`attach_recording` started; :meth:`close` after the loop ends."""

    capture: Capture
    recorder: IncidentRecorder | None
    live: LiveView | None

    def stats(self) -> dict[str, object]:
        return {"recorder": self.recorder.stats() if self.recorder is not None else None,
                "live_view": self.live.stats() if self.live is not None else None,
                "capture": dict(self.capture.counters)}  # fmt: skip

    def close(self) -> None:
        """Stop the frame encoder and the live view; write an open incident as it is."""
        self.capture.close()
        if self.live is not None:
            self.live.close()
        if self.recorder is not None:
            self.recorder.close()


def attach_recording(cfg: SupervisorConfig, loop: ControlLoop, directory: Path | None, *,
                     live: bool = True) -> Recording | None:  # fmt: skip
    """Start what the config asks for and hook it into the loop, its drives and its camera.

    ``directory`` is where recordings go (None: no recorder). Set-up path.

    Raises:
        OSError: the live view's address cannot be bound.
    """
    recorder = IncidentRecorder(cfg.recorder, directory) if directory is not None else None
    viewer = LiveView(cfg.live_view) if live and cfg.live_view.enabled else None
    sinks: list[Sink] = [s for s in (recorder, viewer) if s is not None]
    if not sinks:
        return None
    rate = cfg.recorder.frame_rate_hz if recorder is not None else 0.0
    rate = max(rate, cfg.live_view.frame_rate_hz if viewer is not None else 0.0)
    capture = Capture(sinks, frame_rate_hz=rate, frame_width_px=cfg.recorder.frame_width_px,
                      jpeg_quality=cfg.recorder.jpeg_quality)  # fmt: skip
    if viewer is not None:
        viewer.start()
    if recorder is not None:
        recorder.start()
    capture.start()
    # the drive edge's frame taps (DriveBus.taps: every frame in and out) and the camera's
    # frame taps, where the loop's drives and source have them (simulated and scenario sources
    # have no camera)
    can_taps = getattr(loop.drives, "taps", None)
    if isinstance(can_taps, list):
        can_taps.append(capture)
    loop.observers.append(capture)  # first: the tick's messages are in the ring before its triggers
    if recorder is not None:
        loop.observers.append(recorder)
    frame_taps = getattr(loop.source, "frame_taps", None)
    if isinstance(frame_taps, list):
        frame_taps.append(capture.on_frame)
    return Recording(capture, recorder, viewer)
