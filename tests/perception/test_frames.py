"""Frame sources on real files, a generated video, and stall detection (no models needed)."""

from __future__ import annotations

import itertools
import os
import shutil
import struct
import threading
import time
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from perception.helpers import write_video
from supervisor.errors import SourceError
from supervisor.perception.frames import (
    Frame,
    FrameSource,
    ImageFolderSource,
    SourceKind,
    open_source,
    parse_source_spec,
    read_image,
)
from supervisor.perception.grabber import FrameGrabber


@pytest.mark.parametrize(
    ("spec", "kind", "target"),
    [
        ("camera:2", SourceKind.CAMERA, "2"),
        ("0", SourceKind.CAMERA, "0"),
        ("video:/x/clip.mp4", SourceKind.VIDEO, "/x/clip.mp4"),
        ("clip.avi", SourceKind.VIDEO, "clip.avi"),
        ("rtsp://cam.local/stream", SourceKind.STREAM, "rtsp://cam.local/stream"),
        ("gst:v4l2src ! appsink", SourceKind.GSTREAMER, "v4l2src ! appsink"),
        ("images:/data/frames", SourceKind.IMAGES, "/data/frames"),
    ],
)
def test_parse_source_spec(spec: str, kind: SourceKind, target: str) -> None:
    parsed = parse_source_spec(spec)
    assert (parsed.kind, parsed.target) == (kind, target)


@pytest.mark.parametrize(
    ("spec", "needle"), [("", "empty"), ("camera:abc", "must be a number"), ("webcam:1", "unknown kind")]
)
def test_bad_source_spec_is_a_clear_error(spec: str, needle: str) -> None:
    with pytest.raises(SourceError, match=needle):
        parse_source_spec(spec)


def test_image_folder_in_name_order_with_media_time(tmp_path: Path, data_dir: Path) -> None:
    people = sorted((data_dir / "people").glob("*.jpg"))[:3]
    for i, src in enumerate(reversed(people)):
        shutil.copy(src, tmp_path / f"{i:02d}.jpg")
    (tmp_path / "notes.txt").write_text("not an image")
    with open_source(f"images:{tmp_path}") as source:
        frames = list(source)
    assert [f.index for f in frames] == [0, 1, 2]
    assert [f.t_capture for f in frames] == pytest.approx([0.0, 1 / 30, 2 / 30])
    assert frames[0].image_bgr.shape == cv2.imread(str(people[-1])).shape  # 00.jpg is the last one


def test_empty_image_folder_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match="no image files"):
        ImageFolderSource(tmp_path)


def test_real_video_frames_carry_media_timestamps(data_dir: Path) -> None:
    with open_source(f"video:{data_dir / 'people/assemblyai__video__walking.mp4'}") as source:
        assert source.nominal_fps == pytest.approx(30.0)
        frames = [f for _, f in zip(range(10), source, strict=False)]
    assert [f.index for f in frames] == list(range(10))
    assert [f.t_capture for f in frames] == pytest.approx([i / 30 for i in range(10)], abs=1e-3)
    assert frames[0].image_bgr.shape == (720, 1280, 3)


def test_generated_video_round_trip_and_mirror(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    frames = [np.full((48, 64, 3), 10 * i, np.uint8) for i in range(12)]
    frames[0][:, :32] = 200  # left half bright: mirrored it is the right half
    frames[0] = frames[0] + rng.integers(0, 3, frames[0].shape, dtype=np.uint8)
    path = write_video(tmp_path / "gen.mp4", frames, fps=25.0)
    with open_source(f"video:{path}") as source:
        plain = list(source)
    with open_source(f"video:{path}", mirror=True) as source:
        mirrored = list(source)
    assert len(plain) == 12 == len(mirrored)
    assert plain[-1].t_capture == pytest.approx(11 / 25, abs=1e-3)
    assert plain[0].image_bgr[:, :32].mean() > 150 > plain[0].image_bgr[:, 32:].mean()
    assert mirrored[0].image_bgr[:, 32:].mean() > 150 > mirrored[0].image_bgr[:, :32].mean()


def test_missing_camera_is_a_clear_error() -> None:
    with pytest.raises(SourceError, match="camera 9: cannot open"):
        open_source("camera:9")


def test_missing_empty_and_corrupt_files_are_clear_errors(tmp_path: Path) -> None:
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    corrupt = tmp_path / "corrupt.jpg"
    corrupt.write_bytes(b"\xff\xd8 this is not a jpeg")
    with pytest.raises(SourceError, match="not found"):
        open_source(f"video:{tmp_path / 'nothere.mp4'}")
    with pytest.raises(SourceError, match=r"empty\.mp4: cannot be opened or decoded"):
        open_source(f"video:{empty}")
    with pytest.raises(SourceError, match=r"corrupt\.jpg: cannot be decoded"):
        read_image(corrupt)


class _StoppingSource(FrameSource):
    """A live source that delivers ``n`` frames and then blocks, like an unplugged camera."""

    name = "stopping"
    live = True

    def __init__(self, n: int) -> None:
        self._n = n
        self._i = 0
        self.released = threading.Event()

    def read(self) -> Frame | None:
        if self._i >= self._n:
            self.released.wait()  # blocks until close(): the driver never returns
            return None
        self._i += 1
        return Frame(np.zeros((8, 8, 3), np.uint8), float(self._i), self._i - 1)

    def close(self) -> None:
        self.released.set()


class _FailingSource(_StoppingSource):
    def read(self) -> Frame | None:
        if self._i >= self._n:
            raise OSError("device disconnected")
        return super().read()


def test_a_source_that_stops_delivering_is_reported_as_stalled() -> None:
    source = _StoppingSource(3)
    grabber = FrameGrabber(source, timeout_s=0.5).start()
    try:
        assert grabber.next_frame(2.0) is not None
        while grabber.health().frames < 3:
            grabber.next_frame(0.1)
        arrived = grabber.health()
        assert arrived.frames == 3 and not arrived.finished
        assert arrived.age_s is not None
        now = grabber._last_arrival  # type: ignore[attr-defined]  # the newest arrival, to reason from
        assert not grabber.health(now + 0.4).stalled
        assert grabber.health(now + 0.6).stalled
    finally:
        grabber.close(join_timeout=0.1)  # returns although the read never does
        source.close()  # lets the abandoned reader thread end


def test_a_read_error_ends_the_source_without_raising() -> None:
    grabber = FrameGrabber(_FailingSource(2), timeout_s=5.0).start()
    try:
        while not grabber.health().finished:
            grabber.next_frame(0.1)
        health = grabber.health()
    finally:
        grabber.close()
    assert health.finished and health.stalled
    assert health.error is not None and "device disconnected" in health.error


def test_a_fast_source_drops_old_frames_and_keeps_the_newest() -> None:
    grabber = FrameGrabber(_StoppingSource(20), timeout_s=5.0).start()
    try:
        while grabber.health().frames < 20:
            threading.Event().wait(0.01)
        newest = grabber.next_frame(1.0)
        health = grabber.health()
    finally:
        grabber.close()
    assert newest is not None and newest.index == 19
    assert health.dropped == 19


def test_stream_url_is_a_live_source_with_monotonic_capture_times(
    http_files: tuple[str, Path], tmp_path: Path
) -> None:
    base, www = http_files
    frames = [np.full((48, 64, 3), 20 * i, np.uint8) for i in range(6)]
    write_video(www / "live.mp4", frames, fps=30.0)
    before = time.monotonic()
    with open_source(f"stream:{base}/live.mp4") as source:
        assert source.live
        got = list(source)
    after = time.monotonic()
    assert len(got) == 6
    times = [f.t_capture for f in got]
    assert times == sorted(times) and before <= times[0] and times[-1] <= after


def test_gstreamer_pipeline_without_gstreamer_support_is_a_clear_error() -> None:
    if "GStreamer:                   YES" in cv2.getBuildInformation():
        pytest.skip("this OpenCV has GStreamer: the pipeline might open")
    with pytest.raises(SourceError, match=r"GStreamer pipeline 'videotestsrc ! appsink': cannot be opened"):
        open_source("gst:videotestsrc ! appsink")


class _SlowFileSource(_StoppingSource):
    """A file (not live) that decodes slower than its 30 frames/s media time."""

    live = False

    def __init__(self, n: int) -> None:
        super().__init__(n)
        self.decoded_at: list[float] = []

    def read(self) -> Frame | None:
        if self._i >= self._n:
            return None
        time.sleep(0.1)  # 100 ms a frame for a 33 ms frame period
        frame = Frame(np.zeros((4, 4, 3), np.uint8), self._i / 30.0, self._i)
        self._i += 1
        self.decoded_at.append(time.monotonic())
        return frame


def test_a_file_decoded_slower_than_real_time_is_stamped_on_arrival_not_behind() -> None:
    source = _SlowFileSource(8)
    grabber = FrameGrabber(source, timeout_s=5.0, realtime=True).start()
    got = []
    try:
        for _ in range(100):  # bounded: the source ends after 8 frames
            frame = grabber.next_frame(0.5)
            if frame is not None:
                got.append(frame)
            elif grabber.health().finished:
                break
    finally:
        grabber.close()
    assert got
    # without the slip a frame would be stamped with its media time, up to 0.5 s before it existed
    assert all(f.t_capture >= source.decoded_at[f.index] for f in got)
    assert all(a.t_capture < b.t_capture for a, b in itertools.pairwise(got))


# --- hostile input (issue 10, item 14) --------------------------------------------------------
def _black_png(path: Path, width: int, height: int) -> Path:
    # a real, decodable 1-bit PNG: tiny on disk, width × height × 3 bytes once decoded to BGR
    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    packer = zlib.compressobj(9)
    row = b"\x00" * (1 + (width + 7) // 8)  # filter byte + packed bits
    idat = b"".join(packer.compress(row) for _ in range(height)) + packer.flush()
    header = struct.pack(">IIBBBBB", width, height, 1, 0, 0, 0, 0)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")
    path.write_bytes(png)
    return path


@pytest.mark.parametrize("side", [20_000, 7_000, 3_000])
def test_an_image_with_too_many_pixels_is_refused_before_it_is_decoded(tmp_path: Path, side: int) -> None:
    bomb = _black_png(tmp_path / "bomb.png", side, side)
    assert bomb.stat().st_size < 400_000  # 20000²: 1.2 GB decoded

    with pytest.raises(SourceError, match=r"bomb\.png: \d+ megapixels, more than the 5\.0"):
        read_image(bomb)


def test_a_real_large_png_over_the_cap_is_refused(tmp_path: Path) -> None:
    big = tmp_path / "big.png"
    assert cv2.imwrite(str(big), np.zeros((7000, 6000, 1), np.uint8))  # 42 MP, a few hundred KB

    with pytest.raises(SourceError, match="42 megapixels"):
        read_image(big)


def test_a_fifo_is_called_a_fifo_not_missing(tmp_path: Path) -> None:
    fifo = tmp_path / "frames.png"
    os.mkfifo(fifo)
    video_fifo = tmp_path / "clip.mp4"
    os.mkfifo(video_fifo)

    with pytest.raises(SourceError, match=r"frames\.png: is a FIFO \(named pipe\), not a file"):
        read_image(fifo)
    with pytest.raises(SourceError, match=r"clip\.mp4: is a FIFO"):
        open_source(f"video:{video_fifo}")
