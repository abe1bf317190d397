"""Foxglove channels in one ``foxglove.Context``: an MCAP file's, or the live view's.

:class:`ChannelSet` turns the recorder's :class:`~supervisor.recording.messages.Item` payloads
into Foxglove messages and logs them with their own time. One set per context: the MCAP writer
(one file) and the WebSocket server (the live view) each have their own, so a recording never
reaches the live view's clients or the other way round. Not for the tick path: logging encodes
(protobuf, JSON) and is done by the recorder's writer thread or the live view's sender thread.
"""

from __future__ import annotations

import json
import math
from typing import Any

import foxglove
from foxglove.channels import CompressedImageChannel, ImageAnnotationsChannel, PoseInFrameChannel
from foxglove.messages import (
    Color,
    CompressedImage,
    ImageAnnotations,
    Point2,
    PointsAnnotation,
    PointsAnnotationType,
    Pose,
    PoseInFrame,
    Quaternion,
    TextAnnotation,
    Timestamp,
    Vector3,
)

from supervisor.recording import topics
from supervisor.recording.drawing import HAND_CONNECTIONS, POSE_CONNECTIONS
from supervisor.recording.messages import Item, JpegFrame
from supervisor.vocabulary import Pose2D

_OPERATOR = Color(r=0.1, g=0.9, b=0.2, a=1.0)
_OTHER_HAND = Color(r=0.9, g=0.8, b=0.1, a=1.0)
_POSE = Color(r=0.2, g=0.6, b=1.0, a=1.0)
_LABEL_BG = Color(r=0.0, g=0.0, b=0.0, a=0.6)
_WHITE = Color(r=1.0, g=1.0, b=1.0, a=1.0)


def _stamp(ns: int) -> Timestamp:
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def json_schema(topic: str) -> foxglove.Schema:
    name, schema = topics.JSON_SCHEMAS[topic]
    return foxglove.Schema(name=name, encoding="jsonschema", data=json.dumps(schema).encode())


def _lines(points: list[list[float]], pairs: tuple[tuple[int, int], ...], w: int, h: int,
           min_visibility: float | None = None) -> list[Point2]:  # fmt: skip
    """Point pairs of a line list; with ``min_visibility``, only between points seen that well."""
    out: list[Point2] = []
    for a, b in pairs:
        if a >= len(points) or b >= len(points):
            continue
        pa, pb = points[a], points[b]
        if min_visibility is not None and min(pa[2], pb[2]) < min_visibility:
            continue
        out += [Point2(x=pa[0] * w, y=pa[1] * h), Point2(x=pb[0] * w, y=pb[1] * h)]
    return out


def image_annotations(landmarks: dict[str, Any], width: int, height: int, ns: int) -> ImageAnnotations:
    """The hands (operator green, others yellow) and poses drawn over a frame of this size."""
    stamp = _stamp(ns)
    lines: list[PointsAnnotation] = []
    texts: list[TextAnnotation] = []
    for pose in landmarks.get("poses", []):
        pts = _lines(pose["points"], POSE_CONNECTIONS, width, height, min_visibility=0.5)
        lines.append(PointsAnnotation(timestamp=stamp, type=PointsAnnotationType.LineList, points=pts,
                                      outline_color=_POSE, thickness=2.0))  # fmt: skip
    for hand in landmarks.get("hands", []):
        color = _OPERATOR if hand.get("operator") else _OTHER_HAND
        pts = _lines(hand["points"], HAND_CONNECTIONS, width, height)
        lines.append(PointsAnnotation(timestamp=stamp, type=PointsAnnotationType.LineList, points=pts,
                                      outline_color=color, thickness=2.0))  # fmt: skip
        wrist = hand["points"][0]
        texts.append(TextAnnotation(
            timestamp=stamp, position=Point2(x=wrist[0] * width, y=wrist[1] * height + 14),
            text=f"{hand['gesture']} {hand['confidence']:.2f}", font_size=12.0,
            text_color=_WHITE, background_color=_LABEL_BG,
        ))  # fmt: skip
    return ImageAnnotations(points=lines, texts=texts)


def _yaw_quaternion(theta: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))


class ChannelSet:
    """The recorder's topics as channels of one context, created when first used."""

    def __init__(self, context: foxglove.Context) -> None:
        self._context = context
        self._channels: dict[str, Any] = {}
        self._image_size = (0, 0)

    def _channel(self, topic: str) -> Any:
        channel = self._channels.get(topic)
        if channel is None:
            ctx = self._context
            if topic == topics.IMAGE:
                channel = CompressedImageChannel(topic, context=ctx)
            elif topic == topics.ANNOTATIONS:
                channel = ImageAnnotationsChannel(topic, context=ctx)
            elif topic == topics.BASE_POSE:
                channel = PoseInFrameChannel(topic, context=ctx)
            else:
                channel = foxglove.Channel(topic, schema=json_schema(topic), message_encoding="json",
                                           context=ctx)
            self._channels[topic] = channel
        return channel

    def create_all(self) -> ChannelSet:
        """Every topic's channel now (the live view: clients see all topics from the start)."""
        for topic in (topics.IMAGE, topics.ANNOTATIONS, topics.BASE_POSE, *topics.JSON_SCHEMAS):
            self._channel(topic)
        return self

    def log(self, item: Item) -> None:
        """Log one item at its own time (raises what the SDK raises: the caller counts it)."""
        ns = item.log_time_ns
        payload = item.payload
        if item.topic == topics.IMAGE:
            assert isinstance(payload, JpegFrame)
            self._image_size = (payload.width, payload.height)
            msg: Any = CompressedImage(timestamp=_stamp(ns), frame_id=topics.CAMERA_FRAME_ID,
                                       data=payload.data, format="jpeg")  # fmt: skip
        elif item.topic == topics.ANNOTATIONS:
            msg = image_annotations(payload, *self._image_size, ns)
        elif item.topic == topics.BASE_POSE:
            assert isinstance(payload, Pose2D)
            pose = Pose(position=Vector3(x=payload.x, y=payload.y, z=0.0),
                        orientation=_yaw_quaternion(payload.theta))
            msg = PoseInFrame(timestamp=_stamp(ns), frame_id=topics.ODOM_FRAME_ID, pose=pose)
        else:
            msg = payload
        self._channel(item.topic).log(msg, log_time=ns)

    def has_sinks(self) -> bool:
        """Whether anyone listens (the live view skips the encoding while nobody is connected)."""
        return any(channel.has_sinks() for channel in self._channels.values())

    def close(self) -> None:
        for channel in self._channels.values():
            channel.close()
        self._channels.clear()
