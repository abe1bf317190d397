"""Frame sources: camera index, video file, stream URL, GStreamer pipeline, folder of images.

Every :class:`Frame` carries its index and its capture time ``t_capture`` in seconds:

* live sources (camera, stream, GStreamer): ``time.monotonic()`` right after the grab;
* files (video, image folder): the media timestamp (``CAP_PROP_POS_MSEC``; for images
  ``index * interval_s``), starting at 0. A consumer that mixes file frames with a live clock
  (the daemon) shifts them itself.

:meth:`FrameSource.read` blocks until the next frame and returns ``None`` when a finite source has
no more. Opening errors raise :class:`~supervisor.errors.SourceError` naming the device
or file. Stall detection (no frame for ``camera_timeout_s``) lives in
:mod:`supervisor.perception.grabber`, because a blocked ``read`` cannot time itself out.
"""

from __future__ import annotations

import stat
import time
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from supervisor.errors import SourceError
from supervisor.perception.native_log import quiet_native_stderr, silence_python_loggers

ImageBGR = npt.NDArray[np.uint8]

IMAGE_SUFFIXES = frozenset({".jpg", ".jpeg", ".png", ".bmp", ".webp", ".tif", ".tiff"})
_STREAM_SCHEMES = ("rtsp://", "rtmp://", "http://", "https://", "udp://", "tcp://")


@dataclass(frozen=True, slots=True, eq=False)
class Frame:
    """One decoded frame (BGR, as OpenCV delivers it)."""

    image_bgr: ImageBGR
    t_capture: float
    index: int

    @property
    def width(self) -> int:
        return int(self.image_bgr.shape[1])

    @property
    def height(self) -> int:
        return int(self.image_bgr.shape[0])


class SourceKind(StrEnum):
    """What a source spec names."""

    CAMERA = "camera"
    VIDEO = "video"
    STREAM = "stream"
    GSTREAMER = "gst"
    IMAGES = "images"


@dataclass(frozen=True, slots=True)
class SourceSpec:
    """A parsed ``--source`` string."""

    kind: SourceKind
    target: str

    @property
    def live(self) -> bool:
        """Live sources are timed by the monotonic clock and can stall."""
        return self.kind in (SourceKind.CAMERA, SourceKind.STREAM, SourceKind.GSTREAMER)

    def __str__(self) -> str:
        return f"{self.kind.value}:{self.target}"


def parse_source_spec(spec: str) -> SourceSpec:
    """Parse ``camera:0``, ``video:PATH``, ``images:DIR``, ``stream:URL``, ``gst:PIPELINE``.

    A bare integer is a camera index, a URL a stream, a directory an image folder and any other
    path a video file.

    Raises:
        SourceError: empty spec, unknown prefix, or a camera index that is not a number.
    """
    text = spec.strip()
    if not text:
        raise SourceError("frame source: empty source spec (expected e.g. camera:0 or video:clip.mp4)")
    prefix, sep, rest = text.partition(":")
    kinds = {k.value: k for k in SourceKind}
    if sep and prefix in kinds:
        kind, target = kinds[prefix], rest
    elif text.isdigit():
        kind, target = SourceKind.CAMERA, text
    elif text.startswith(_STREAM_SCHEMES):
        kind, target = SourceKind.STREAM, text
    elif Path(text).is_dir():
        kind, target = SourceKind.IMAGES, text
    elif sep and len(prefix) > 1 and prefix.isalpha() and not Path(text).exists():
        raise SourceError(
            f"frame source {text!r}: unknown kind {prefix!r} (expected one of: "
            + ", ".join(k.value for k in SourceKind) + ")"
        )
    else:
        kind, target = SourceKind.VIDEO, text
    if not target:
        raise SourceError(f"frame source {text!r}: nothing after '{prefix}:'")
    if kind is SourceKind.CAMERA and not target.isdigit():
        raise SourceError(f"frame source {text!r}: camera index must be a number, got {target!r}")
    return SourceSpec(kind, target)


class FrameSource:
    """Base of every source: an iterator of frames that must be closed."""

    name: str = "source"
    live: bool = False
    nominal_fps: float | None = None  # frames per second the source claims, if it says
    frame_count: int | None = None  # frames in a finite source, if known

    def read(self) -> Frame | None:
        """Block until the next frame; ``None`` when a finite source is exhausted.

        Raises:
            SourceError: the device or file fails while reading.
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release the device or file. Safe to call twice."""

    def __iter__(self) -> Iterator[Frame]:
        while (frame := self.read()) is not None:
            yield frame

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _mirror(image: ImageBGR, mirror: bool) -> ImageBGR:
    return np.ascontiguousarray(image[:, ::-1]) if mirror else image


class CaptureSource(FrameSource):
    """Anything ``cv2.VideoCapture`` opens: a camera index, a video file, a URL, a pipeline."""

    def __init__(self, spec: SourceSpec, *, mirror: bool = False) -> None:
        """Open the device or file.

        Raises:
            SourceError: it does not exist or cannot be opened or decoded; the message names it.
        """
        silence_python_loggers()
        self.name = str(spec)
        self.live = spec.live
        self._mirror = mirror
        self._index = 0
        self._fps = 0.0
        if spec.kind is SourceKind.VIDEO and (problem := not_a_regular_file(Path(spec.target))):
            raise SourceError(f"video file {spec.target}: {problem}")
        with quiet_native_stderr() as native:
            if spec.kind is SourceKind.CAMERA:
                cap = cv2.VideoCapture(int(spec.target))
            elif spec.kind is SourceKind.GSTREAMER:
                cap = cv2.VideoCapture(spec.target, cv2.CAP_GSTREAMER)
            else:
                cap = cv2.VideoCapture(spec.target)
        if not cap.isOpened():
            cap.release()
            raise SourceError(self._open_error(spec, native))
        pixels = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH) or 0) * int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT) or 0)
        if pixels > MAX_IMAGE_PIXELS:
            cap.release()
            raise SourceError(f"{self.name}: {pixels / 1e6:.0f} megapixels per frame, more than the "
                              f"{MAX_IMAGE_PIXELS / 1e6:.1f} this reads")  # fmt: skip
        self._cap: cv2.VideoCapture | None = cap
        self._fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.nominal_fps = self._fps or None
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self.frame_count = None if self.live or count <= 0 else count

    @staticmethod
    def _open_error(spec: SourceSpec, native: Sequence[str]) -> str:
        hint = f" ({native[-1].strip()})" if native else ""
        if spec.kind is SourceKind.CAMERA:
            return f"camera {spec.target}: cannot open the video device (not connected, or busy?)"
        if spec.kind is SourceKind.VIDEO:
            return f"video file {spec.target}: cannot be opened or decoded (empty or corrupt?){hint}"
        if spec.kind is SourceKind.GSTREAMER:
            return f"GStreamer pipeline {spec.target!r}: cannot be opened (OpenCV built with GStreamer?)"
        return f"stream {spec.target}: cannot be opened{hint}"

    def read(self) -> Frame | None:
        if self._cap is None:
            return None
        ok, image = self._cap.read()
        grabbed = time.monotonic()
        if not ok or image is None:
            return None
        if self.live:
            t = grabbed
        else:
            msec = float(self._cap.get(cv2.CAP_PROP_POS_MSEC))
            # Some containers report no timestamps: fall back to the nominal frame rate.
            t = msec / 1000.0 if msec > 0.0 or self._index == 0 else self._index / (self._fps or 30.0)
        frame = Frame(_mirror(np.asarray(image, dtype=np.uint8), self._mirror), t, self._index)
        self._index += 1
        return frame

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


# The bound follows the memory the daemon may use (the unit's MemoryMax=1G). Measured peak RSS of
# ``run --source images:`` (both models, three PNGs; tests/perception/test_image_memory.py):
# 541 MiB with 0.3 MP images, 766 MiB at 5.0 MP, 971 MiB at 8.3 MP: about 48 MiB per megapixel
# (decoded BGR, its mirrored and RGB copies, MediaPipe's own copies per landmarker, the padded
# zoom-out frame, the frames in flight between grabber, pipeline and pose worker). Keeping 150 MiB
# of MemoryMax for the rest (journal, reload child, DDS): (1024 - 541 - 150) / 48 = 6.9 MP, so
# 5.0 MP (2592 × 1944, a 5 MP sensor; 1080p is 2.1). 40 MP once peaked at 1.76 GB, and a 389 KB
# PNG of 20000 × 20000 once decoded to 5 GB in ``detect``. A larger photo must be scaled down.
MAX_IMAGE_PIXELS = 2592 * 1944


def not_a_regular_file(path: Path) -> str | None:
    """Why ``path`` is not a regular file to read (``None`` if it is one), e.g. "a FIFO"."""
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return "not found"
    except OSError as exc:  # a symlink loop, a NUL byte, a too-long name
        return f"cannot be inspected ({exc.strerror or exc})"
    except ValueError:
        return "not a valid path (NUL byte)"
    for test, what in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device")):  # fmt: skip
        if test(mode):
            return f"is {what}, not a file"
    return None


def image_pixels(path: Path) -> int | None:
    """Width × height from the image's header, without decoding it (``None``: unknown format).

    A header beyond Pillow's own bomb limit gives just more than that limit.
    """
    from PIL import Image, UnidentifiedImageError  # noqa: PLC0415 - only where images are read

    try:
        with warnings.catch_warnings(), Image.open(path) as header:  # reads the header only
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # we judge the size
            width, height = header.size
    except Image.DecompressionBombError:  # Pillow's own limit, far above ours
        return 2 * int(Image.MAX_IMAGE_PIXELS or 0) + 1
    except (UnidentifiedImageError, OSError, ValueError):
        return None
    return int(width) * int(height)


def read_image(path: Path) -> ImageBGR:
    """Decode one image file of at most :data:`MAX_IMAGE_PIXELS`.

    Raises:
        SourceError: missing, not a regular file, too many pixels, unreadable or not a decodable
            image; the message names the file and says which.
    """
    problem = not_a_regular_file(path)
    if problem is not None:
        raise SourceError(f"image {path}: {problem}")
    pixels = image_pixels(path)
    if pixels is None:
        raise SourceError(f"image {path}: cannot be decoded (corrupt or not an image)")
    if pixels > MAX_IMAGE_PIXELS:
        raise SourceError(
            f"image {path}: {pixels / 1e6:.0f} megapixels, more than the {MAX_IMAGE_PIXELS / 1e6:.1f} "
            "this reads (scale it down)"
        )
    data = np.fromfile(path, dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if image is None:
        raise SourceError(f"image {path}: cannot be decoded (corrupt or not an image)")
    decoded: ImageBGR = image.astype(np.uint8, copy=False)
    return decoded


class ImageFolderSource(FrameSource):
    """The images of a folder in name order, spaced ``interval_s`` apart in media time."""

    def __init__(self, folder: Path, *, mirror: bool = False, interval_s: float = 1.0 / 30.0) -> None:
        """List the folder.

        Raises:
            SourceError: not a folder, or it holds no image files.
        """
        self.name = f"images:{folder}"
        if not folder.is_dir():
            raise SourceError(f"image folder {folder}: not found")
        self._files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self._files:
            raise SourceError(
                f"image folder {folder}: no image files ({', '.join(sorted(IMAGE_SUFFIXES))})"
            )
        self._mirror = mirror
        self._interval = interval_s
        self._index = 0
        self.nominal_fps = 1.0 / interval_s
        self.frame_count = len(self._files)

    @property
    def files(self) -> tuple[Path, ...]:
        return tuple(self._files)

    def read(self) -> Frame | None:
        if self._index >= len(self._files):
            return None
        image = read_image(self._files[self._index])
        frame = Frame(_mirror(image, self._mirror), self._index * self._interval, self._index)
        self._index += 1
        return frame


def open_source(spec: str | SourceSpec, *, mirror: bool = False) -> FrameSource:
    """Open the frame source a spec names (see :func:`parse_source_spec`).

    Raises:
        SourceError: the spec is malformed or the device/file cannot be opened.
    """
    parsed = spec if isinstance(spec, SourceSpec) else parse_source_spec(spec)
    if parsed.kind is SourceKind.IMAGES:
        return ImageFolderSource(Path(parsed.target), mirror=mirror)
    return CaptureSource(parsed, mirror=mirror)
