"""The recorder's and the live view's topics, and the JSON schemas of the project's own ones.

Camera frames, their annotations and the base's pose use Foxglove's standard schemas
(``foxglove.CompressedImage``, ``foxglove.ImageAnnotations``, ``foxglove.PoseInFrame``, protobuf),
so Foxglove's Image and 3D panels show them as they are. The rest is JSON with a JSON Schema
named ``gesture_supervisor.*``: readable by the Raw Messages and Plot panels, ``mcap cat --json``
and any JSON tool. Field names follow ``status --json`` and the journal.
"""

from __future__ import annotations

IMAGE = "/camera/image"
ANNOTATIONS = "/camera/annotations"
LANDMARKS = "/perception/landmarks"
EVIDENCE = "/evidence"
INPUTS = "/core/inputs"
STATE = "/core/state"
EVENTS = "/core/events"
PERSONS = "/persons"
CAN = "/can"
BASE_POSE = "/base/pose"
INCIDENT = "/incident"

CAMERA_FRAME_ID = "camera"
ODOM_FRAME_ID = "odom"

_NUM = {"type": ["number", "null"]}
_STR = {"type": ["string", "null"]}
_BOOL = {"type": "boolean"}
_INT = {"type": "integer"}
_POINTS = {"type": "array", "items": {"type": "array", "items": {"type": "number"}}}
_COMMAND = {
    "type": "object",
    "properties": {"action": _STR, "linear_mps": _NUM, "angular_radps": _NUM, "direction": _STR,
                   "speed_scale": _NUM, "cause": _STR},
}  # fmt: skip
_HAND = {
    "type": ["object", "null"],
    "properties": {"gesture": _STR, "confidence": _NUM, "direction": _STR, "angle_deg": _NUM,
                   "handedness": _STR},
}  # fmt: skip
_EVIDENCE = {
    "evidence_t": _NUM, "hand": _HAND, "persons_t": _NUM,
    "faults": {"type": "array", "items": {"type": "string"}},
}  # fmt: skip
_PERSONS = {
    "type": "array",
    "items": {"type": "object",
              "properties": {"track_id": {"type": ["integer", "null"]}, "distance_m": _NUM,
                             "uncertainty_m": _NUM}},
}  # fmt: skip


def _object(title: str, properties: dict[str, object]) -> dict[str, object]:
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
            "type": "object", "properties": properties}  # fmt: skip


# topic -> (schema name, JSON schema) for the JSON channels
JSON_SCHEMAS: dict[str, tuple[str, dict[str, object]]] = {
    STATE: ("gesture_supervisor.State", _object("the core's state after one tick", {
        "tick": _INT, "state": _STR, "causes": {"type": "array", "items": {"type": "string"}},
        "speed_scale": _NUM, "command": _COMMAND,
    })),
    EVIDENCE: ("gesture_supervisor.Evidence", _object("the newest evidence sample the loop took",
                                                       _EVIDENCE)),
    INPUTS: ("gesture_supervisor.TickInputs", _object("what the core got in one tick", {
        **_EVIDENCE, "reset_requested": _BOOL, "remote_estop": _BOOL,
        "odometry": {"type": ["object", "null"],
                     "properties": {"x_m": _NUM, "y_m": _NUM, "theta_rad": _NUM}},
    })),
    PERSONS: ("gesture_supervisor.Persons", _object("people seen and their distances", {
        "persons": _PERSONS, "persons_t": _NUM,
    })),
    EVENTS: ("gesture_supervisor.Event", _object("one event of the core (as in the journal)", {
        "t": _NUM, "kind": _STR,
    })),
    CAN: ("gesture_supervisor.CanFrame", _object("one CAN frame in or out of the drive edge", {
        "direction": {"type": "string", "enum": ["rx", "tx"]}, "id": _INT, "id_hex": _STR,
        "dlc": _INT, "data_hex": _STR, "bus_timestamp": _NUM,
    })),
    LANDMARKS: ("gesture_supervisor.Landmarks", _object("hand and pose landmarks of one frame (0..1)", {
        "frame_index": _INT, "t_capture": _NUM, "image_width": _INT, "image_height": _INT,
        "hands": {"type": "array", "items": {"type": "object", "properties": {
            "gesture": _STR, "frame_gesture": _STR, "confidence": _NUM, "operator": _BOOL,
            "look": _STR, "handedness": _STR, "track_id": {"type": ["integer", "null"]},
            "points": _POINTS}}},
        "poses": {"type": "array", "items": {"type": "object", "properties": {
            "distance_m": _NUM, "zone": _STR, "points": _POINTS}}},
    })),
    INCIDENT: ("gesture_supervisor.Incident", _object("why this recording was made", {
        "trigger": _STR, "cause": _STR, "t": _NUM, "wall_time": _STR,
        "causes": {"type": "array", "items": {"type": "string"}},
        "buffer_s": _NUM, "after_s": _NUM, "dropped_messages": _INT,
    })),
}  # fmt: skip
