"""A PNG contact sheet of a recording's camera frames around its incident, landmarks drawn on.

Up to ``COLUMNS x ROWS`` frames, evenly spaced over the recording with the frame nearest the
incident always among them (framed red); each tile says its time relative to the incident, the
state then and the operator's gesture.
"""

from __future__ import annotations

import bisect
from pathlib import Path
from typing import Any

from supervisor.recording import topics
from supervisor.recording.drawing import HAND_CONNECTIONS, POSE_CONNECTIONS
from supervisor.recording.store import messages

COLUMNS = 4
ROWS = 3
_GREEN = (60, 220, 40)
_YELLOW = (30, 200, 230)
_BLUE = (255, 150, 50)
_RED = (0, 0, 255)


def _pick(count: int, event_index: int, wanted: int) -> list[int]:
    if count <= wanted:
        return list(range(count))
    chosen = {round(i * (count - 1) / (wanted - 1)) for i in range(wanted)}
    if event_index not in chosen:
        chosen.discard(min(chosen, key=lambda i: abs(i - event_index)))
        chosen.add(event_index)
    return sorted(chosen)


def _draw(image: Any, landmarks: dict[str, Any] | None) -> None:
    import cv2  # noqa: PLC0415

    if landmarks is None:
        return
    h, w = image.shape[:2]

    def px(p: list[float]) -> tuple[int, int]:
        return round(p[0] * w), round(p[1] * h)

    for pose in landmarks.get("poses", []):
        pts = pose["points"]
        for a, b in POSE_CONNECTIONS:
            if pts[a][2] >= 0.5 and pts[b][2] >= 0.5:
                cv2.line(image, px(pts[a]), px(pts[b]), _BLUE, 1, cv2.LINE_AA)
    for hand in landmarks.get("hands", []):
        color = _GREEN if hand.get("operator") else _YELLOW
        pts = hand["points"]
        for a, b in HAND_CONNECTIONS:
            cv2.line(image, px(pts[a]), px(pts[b]), color, 1, cv2.LINE_AA)
        x, y = px(pts[0])
        cv2.putText(image, hand["gesture"], (x, min(h - 4, y + 14)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, color, 1,
                    cv2.LINE_AA)  # fmt: skip


def contact_sheet(path: Path, out: Path, *, event_t: float | None = None) -> int:
    """Write the sheet to ``out``; returns the number of frames on it (0: no frames, no file).

    Raises:
        SourceError: the recording cannot be read.
        OSError: the PNG cannot be written.
    """
    import cv2  # noqa: PLC0415
    import numpy as np  # noqa: PLC0415

    frames: list[tuple[int, bytes]] = []
    landmarks: list[tuple[int, dict[str, Any]]] = []
    states: list[tuple[int, str]] = []
    incident_ns: int | None = None
    for topic, ns, payload in messages(path, [topics.IMAGE, topics.LANDMARKS, topics.STATE, topics.EVENTS,
                                              topics.INCIDENT]):  # fmt: skip
        if topic == topics.IMAGE:
            frames.append((ns, payload))
        elif topic == topics.LANDMARKS:
            landmarks.append((ns, payload))
        elif topic == topics.STATE:
            states.append((ns, payload["state"]))
        elif topic == topics.EVENTS and event_t is not None and incident_ns is None \
                and abs(float(payload.get("t", -1e9)) - event_t) < 1e-3:  # fmt: skip
            incident_ns = ns
    if not frames:
        return 0
    if incident_ns is None:
        incident_ns = frames[len(frames) // 2][0]
    times = [ns for ns, _ in frames]
    event_index = min(range(len(frames)), key=lambda i: abs(times[i] - incident_ns))
    chosen = _pick(len(frames), event_index, COLUMNS * ROWS)
    lm_times = [ns for ns, _ in landmarks]
    st_times = [ns for ns, _ in states]
    tiles = []
    for i in chosen:
        ns, jpeg = frames[i]
        image = cv2.imdecode(np.frombuffer(jpeg, dtype=np.uint8), cv2.IMREAD_COLOR)
        if image is None:
            continue
        j = bisect.bisect_right(lm_times, ns) - 1  # the landmarks of this frame (same capture time)
        _draw(image, landmarks[j][1] if j >= 0 and landmarks[j][0] == ns else None)
        k = bisect.bisect_right(st_times, ns) - 1
        state = states[k][1] if k >= 0 else "?"
        label = f"{(ns - incident_ns) / 1e9:+.2f} s {state}"
        cv2.rectangle(image, (0, 0), (image.shape[1], 16), (0, 0, 0), -1)
        cv2.putText(image, label, (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
        if i == event_index:
            cv2.rectangle(image, (0, 0), (image.shape[1] - 1, image.shape[0] - 1), _RED, 3)
        tiles.append(image)
    if not tiles:
        return 0
    h = max(t.shape[0] for t in tiles)
    w = max(t.shape[1] for t in tiles)
    cols = min(COLUMNS, len(tiles))
    rows = -(-len(tiles) // cols)
    sheet = np.zeros((rows * h, cols * w, 3), dtype=np.uint8)
    for n, tile in enumerate(tiles):
        r, c = divmod(n, cols)
        sheet[r * h:r * h + tile.shape[0], c * w:c * w + tile.shape[1]] = tile
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), sheet):
        raise OSError(f"cannot write {out}")
    return len(tiles)
