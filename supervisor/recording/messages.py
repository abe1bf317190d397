"""What the robot saw and decided, as timestamped messages on named topics.

Each function turns one thing the daemon already has (a tick's record, a CAN frame, a perception
result, a shrunk camera frame) into :class:`Item` values: plain Python payloads (dicts, bytes),
so they are cheap to make on the tick and can be held in the ring buffer and written or sent
later, by another thread, through :mod:`supervisor.recording.channels`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from supervisor.recording import topics

if TYPE_CHECKING:
    import can

    from supervisor.perception.pipeline import PerceptionResult
    from supervisor.runtime.control_loop import TickRecord
    from supervisor.vocabulary import Evidence, MotionCommand, Pose2D

# what a JSON payload costs in memory, roughly (the ring's byte bound needs an estimate, not a
# json.dumps on the tick)
JSON_ITEM_BYTES = 400


@dataclass(frozen=True, slots=True)
class Item:
    """One message: loop time ``t`` (s), its wall time in ns, the topic and the payload."""

    t: float
    log_time_ns: int
    topic: str
    payload: Any
    size: int = JSON_ITEM_BYTES


@dataclass(frozen=True, slots=True)
class JpegFrame:
    """A camera frame as kept: JPEG bytes and the size they decode to."""

    data: bytes
    width: int
    height: int
    frame_index: int


class WallTime:
    """Loop time (s, monotonic or simulated) to wall time (ns since the epoch)."""

    def __init__(self, offset_s: float) -> None:
        self.offset_s = offset_s

    def ns(self, t: float) -> int:
        return max(0, int((t + self.offset_s) * 1e9))


def _command(cmd: MotionCommand) -> dict[str, object]:
    return {
        "action": cmd.action.value,
        "linear_mps": round(cmd.linear, 4),
        "angular_radps": round(cmd.angular, 4),
        "direction": cmd.direction.value if cmd.direction is not None else None,
        "speed_scale": round(cmd.speed_scale, 3),
        "cause": cmd.cause,
    }


def _pose(pose: Pose2D | None) -> dict[str, float] | None:
    if pose is None:
        return None
    return {"x_m": round(pose.x, 4), "y_m": round(pose.y, 4), "theta_rad": round(pose.theta, 4)}


def _evidence(ev: Evidence) -> dict[str, object]:
    hand = ev.hand
    return {
        "evidence_t": ev.evidence_t,
        "hand": None if hand is None else {
            "gesture": hand.gesture.value,
            "confidence": round(hand.confidence, 3),
            "direction": hand.direction.value if hand.direction is not None else None,
            "angle_deg": None if hand.angle_deg is None else round(hand.angle_deg, 1),
            "handedness": hand.handedness,
        },
        "persons_t": ev.persons_t,
        "faults": sorted(f.value for f in ev.faults),
    }  # fmt: skip


def persons_payload(ev: Evidence) -> dict[str, object]:
    return {
        "persons": [
            {"track_id": p.track_id, "distance_m": round(p.distance_m, 3),
             "uncertainty_m": round(p.uncertainty_m, 3)}
            for p in ev.persons
        ],
        "persons_t": ev.persons_t,
    }  # fmt: skip


def tick_items(record: TickRecord, wall: WallTime, *, new_evidence: bool) -> list[Item]:
    """A tick's messages: state and command every tick; evidence, inputs and persons when the
    evidence is new (the loop runs faster than the camera); each event; the base's pose."""
    t = record.now
    ns = wall.ns(t)
    result = record.result
    inputs = record.inputs
    items = [Item(t, ns, topics.STATE, {
        "tick": record.index,
        "state": result.state.value,
        "causes": list(result.causes),
        "speed_scale": round(result.speed_scale, 3),
        "command": _command(result.command),
    })]  # fmt: skip
    if new_evidence:
        items.append(Item(t, ns, topics.EVIDENCE, _evidence(record.sample)))
        items.append(Item(t, ns, topics.PERSONS, persons_payload(inputs)))
        items.append(Item(t, ns, topics.INPUTS, {
            **_evidence(inputs),
            "reset_requested": inputs.reset_requested,
            "remote_estop": inputs.remote_estop,
            "odometry": _pose(inputs.odometry),
        }))  # fmt: skip
    items.extend(Item(t, ns, topics.EVENTS, event.as_dict()) for event in result.events)
    odometry = record.feedback.odometry
    if odometry is not None:
        items.append(Item(t, ns, topics.BASE_POSE, odometry))
    return items


def can_item(msg: can.Message, t: float, wall: WallTime) -> Item:
    """One CAN frame in (``rx``) or out (``tx``) of the drive edge."""
    return Item(t, wall.ns(t), topics.CAN, {
        "direction": "rx" if msg.is_rx else "tx",
        "id": msg.arbitration_id,
        "id_hex": f"0x{msg.arbitration_id:03X}",
        "dlc": msg.dlc,
        "data_hex": bytes(msg.data).hex(),
        "bus_timestamp": msg.timestamp,
    }, size=200)  # fmt: skip


def landmarks_payload(result: PerceptionResult, width: int, height: int) -> dict[str, object]:
    """Hand and pose landmarks of one processed frame, normalised (0..1 of width and height)."""
    hands = []
    for hand in result.hands:
        filtered = hand.filtered.gesture if hand.filtered is not None else hand.result.gesture
        hands.append({
            "gesture": filtered.value if filtered is not None else "none",
            "frame_gesture": hand.result.gesture.value,
            "confidence": round(hand.result.confidence, 3),
            "operator": hand.is_operator,
            "look": hand.look,
            "handedness": hand.landmarks.handedness,
            "track_id": hand.track_id,
            "points": [[round(float(x), 4), round(float(y), 4)] for x, y, _z in hand.landmarks.image],
        })  # fmt: skip
    poses = []
    for person in result.persons:
        estimate = person.estimate
        poses.append({
            "distance_m": None if estimate is None else round(estimate.distance_m, 3),
            "zone": None if person.zone is None else person.zone.value,
            "points": [[round(float(p[0]), 4), round(float(p[1]), 4), round(float(v), 3)]
                       for p, v in zip(person.pose.image, person.pose.visibility, strict=True)],
        })  # fmt: skip
    return {"frame_index": result.frame_index, "t_capture": result.t_capture,
            "image_width": width, "image_height": height, "hands": hands, "poses": poses}  # fmt: skip


def landmarks_item(result: PerceptionResult, width: int, height: int, wall: WallTime) -> Item:
    t = result.t_capture
    payload = landmarks_payload(result, width, height)
    return Item(t, wall.ns(t), topics.LANDMARKS, payload, size=JSON_ITEM_BYTES * (1 + len(result.persons)))


def frame_items(frame: JpegFrame, landmarks: dict[str, object] | None, t: float, wall: WallTime
                ) -> list[Item]:  # fmt: skip
    """A kept camera frame and, drawn on it, its landmarks (Foxglove image annotations)."""
    ns = wall.ns(t)
    items = [Item(t, ns, topics.IMAGE, frame, size=len(frame.data) + 100)]
    if landmarks is not None:
        items.append(Item(t, ns, topics.ANNOTATIONS, landmarks))
    return items
