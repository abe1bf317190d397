"""The recordings on disk: listing, reading back, and keeping them within their bounds.

Reading uses the ``mcap`` package (the format's reference reader), not the SDK that wrote them:
what ``incidents`` shows is what any MCAP tool sees. JSON channels are decoded as JSON; camera
frames (``foxglove.CompressedImage``, protobuf) with a three-field wire decoder, since only their
JPEG bytes and timestamp are needed.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from supervisor.errors import SourceError
from supervisor.recording import topics

if TYPE_CHECKING:
    from supervisor.config.recorder import RecorderConfig

SUFFIX = ".mcap"
PREFIX = "incident-"


@dataclass(frozen=True, slots=True)
class RecordingSummary:
    """What ``incidents list`` shows of one file."""

    path: Path
    name: str
    size_bytes: int
    messages: int
    channels: dict[str, int]  # topic -> messages
    schemas: dict[str, str]  # topic -> schema name
    start_ns: int
    end_ns: int
    incident: dict[str, Any]

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9

    def as_dict(self) -> dict[str, object]:
        return {"name": self.name, "path": str(self.path), "size_bytes": self.size_bytes,
                "messages": self.messages, "duration_s": round(self.duration_s, 3),
                "frames": self.channels.get(topics.IMAGE, 0), "channels": self.channels,
                "schemas": self.schemas, "trigger": self.incident.get("trigger"),
                "cause": self.incident.get("cause"), "causes": self.incident.get("causes", []),
                "wall_time": self.incident.get("wall_time")}  # fmt: skip


def recordings(directory: Path) -> list[Path]:
    """The complete recordings in ``directory``, oldest first (names sort by time)."""
    if not directory.is_dir():
        return []
    return sorted(p for p in directory.glob(f"{PREFIX}*{SUFFIX}") if p.is_file())


def _reader(handle: Any) -> Any:
    from mcap.reader import make_reader  # noqa: PLC0415

    return make_reader(handle)


def summarize(path: Path) -> RecordingSummary:
    """Read the summary section and the incident header of one recording.

    Raises:
        SourceError: the file cannot be read or is not an MCAP recording of ours.
    """
    try:
        with open(path, "rb") as handle:
            reader = _reader(handle)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise SourceError(f"{path}: no MCAP summary (not a finished recording)")
            stats = summary.statistics
            channels = {summary.channels[cid].topic: n for cid, n in stats.channel_message_counts.items()}
            schemas = {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()
                       if ch.schema_id in summary.schemas}  # fmt: skip
            incident: dict[str, Any] = {}
            for _schema, _channel, message in reader.iter_messages(topics=[topics.INCIDENT]):
                incident = json.loads(message.data)
                break
    except SourceError:
        raise
    except Exception as exc:  # the mcap reader raises its own and struct errors on a torn file
        raise SourceError(f"{path}: not a readable MCAP file: {exc}") from exc
    return RecordingSummary(path, path.stem, path.stat().st_size, stats.message_count, channels, schemas,
                            stats.message_start_time, stats.message_end_time, incident)  # fmt: skip


def _varint(data: bytes, i: int) -> tuple[int, int]:
    shift = value = 0
    while True:
        byte = data[i]
        i += 1
        value |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return value, i
        shift += 7


def jpeg_of(data: bytes) -> bytes:
    """The ``data`` field (2) of a protobuf ``foxglove.CompressedImage``."""
    i = 0
    while i < len(data):
        key, i = _varint(data, i)
        field, wire = key >> 3, key & 7
        if wire == 2:
            length, i = _varint(data, i)
            if field == 2:
                return data[i:i + length]
            i += length
        elif wire == 0:
            _, i = _varint(data, i)
        elif wire == 1:
            i += 8
        elif wire == 5:
            i += 4
        else:
            raise ValueError(f"unexpected protobuf wire type {wire}")
    raise ValueError("no data field in the CompressedImage")


def messages(path: Path, wanted: list[str] | None = None) -> Iterator[tuple[str, int, Any]]:
    """``(topic, log_time_ns, payload)`` in time order: JSON decoded, images as JPEG bytes, other
    protobuf messages as their raw bytes.

    Raises:
        SourceError: the file cannot be read.
    """
    try:
        with open(path, "rb") as handle:
            reader = _reader(handle)
            for _schema, channel, message in reader.iter_messages(topics=wanted, log_time_order=True):
                if channel.message_encoding == "json":
                    payload: Any = json.loads(message.data)
                elif channel.topic == topics.IMAGE:
                    payload = jpeg_of(message.data)
                else:
                    payload = message.data
                yield channel.topic, message.log_time, payload
    except (OSError, ValueError) as exc:
        raise SourceError(f"{path}: cannot read: {exc}") from exc


def prune(directory: Path, cfg: RecorderConfig, *, keep: Path | None = None) -> list[Path]:
    """Remove the oldest recordings beyond the count, age and size bounds; never ``keep``.

    Returns:
        The files removed.
    """
    files = recordings(directory)
    removed: list[Path] = []
    now = time.time()
    sizes = {p: p.stat().st_size for p in files}
    total = sum(sizes.values())
    limit = cfg.max_total_mb * 1024 * 1024
    for path in files:  # oldest first
        if path == keep:
            continue
        too_many = len(files) - len(removed) > cfg.max_recordings
        too_old = now - path.stat().st_mtime > cfg.max_age_days * 86400
        too_big = total > limit
        if too_many or too_old or too_big:
            path.unlink(missing_ok=True)
            total -= sizes[path]
            removed.append(path)
    # leftovers of a crash while writing are never complete recordings
    for partial in directory.glob(f"{PREFIX}*{SUFFIX}.partial"):
        if now - partial.stat().st_mtime > 3600:
            partial.unlink(missing_ok=True)
    return removed
