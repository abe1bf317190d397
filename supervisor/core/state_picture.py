"""The state machine as an SVG picture, drawn from :data:`~supervisor.core.fsm.TRANSITIONS` (pure).

Each state has its place (``_PLACES``: e-stop left, idle in the middle, the way to motion on the
right); the arrows come from the table: one per (source, destination) pair, carrying every
trigger of that pair with its guard, the two directions of a pair side by side, and an arrow
that would cross another state bent around it. The boot arrow enters ``estop``. No layout
engine: the same tables always give the same file, which a test compares with the committed
``docs/state-machine.svg`` (``gesture-supervisor explain --svg docs/state-machine.svg``).
"""

from __future__ import annotations

import math
from html import escape

from supervisor.core.fsm import TRANSITIONS
from supervisor.vocabulary import State

WIDTH, HEIGHT = 900, 640
# where each state sits: e-stop on the left (every failsafe arrow runs into it), idle in the
# middle (every stop ends there), the way to motion to the right
_PLACES: dict[State, tuple[float, float]] = {
    State.ESTOP: (150.0, 330.0),
    State.IDLE: (430.0, 330.0),
    State.CONFIRMING: (430.0, 110.0),
    State.EXECUTING: (760.0, 110.0),
    State.HOME: (760.0, 550.0),
}
_CENTRE = (WIDTH / 2, HEIGHT / 2)
_BOX = (120.0, 44.0)
_SIDE_OFFSET = 9.0  # the two directions of a pair, apart
_LINE_H = 13.0
# where along an arrow its labels may go, first choice first
_LABEL_AT = (0.4, 0.6, 0.3, 0.7, 0.5, 0.2, 0.8, 0.15, 0.85)
_CHAR_W = 6.3  # the width of a character at font-size 11, roughly (DejaVu Sans)
_ESTOP_COLOUR = "#c62828"
_COLOUR = "#263238"


def _positions() -> dict[State, tuple[float, float]]:
    missing = [s.value for s in State if s not in _PLACES]
    if missing:  # a new state needs a place in the picture (and a test says so)
        raise ValueError(f"state picture: no place for {', '.join(missing)} in _PLACES")
    return dict(_PLACES)


def _blocked(a: tuple[float, float], b: tuple[float, float], places: dict[State, tuple[float, float]]
             ) -> bool:  # fmt: skip
    """Whether the straight line a→b passes through another state's box."""
    for centre in places.values():
        if centre in (a, b):
            continue
        for i in range(1, 20):
            x, y = a[0] + (b[0] - a[0]) * i / 20, a[1] + (b[1] - a[1]) * i / 20
            if abs(x - centre[0]) < _BOX[0] / 2 + 8 and abs(y - centre[1]) < _BOX[1] / 2 + 8:
                return True
    return False


def _border(centre: tuple[float, float], towards: tuple[float, float]) -> tuple[float, float]:
    """Where the line from ``centre`` to ``towards`` leaves the state's box."""
    dx, dy = towards[0] - centre[0], towards[1] - centre[1]
    half_w, half_h = _BOX[0] / 2 + 4, _BOX[1] / 2 + 4
    scale = min(half_w / abs(dx) if dx else math.inf, half_h / abs(dy) if dy else math.inf)
    return centre[0] + dx * scale, centre[1] + dy * scale


def _edges() -> dict[tuple[State, State], list[str]]:
    edges: dict[tuple[State, State], list[str]] = {}
    for row in TRANSITIONS:
        guard = f" [{row.condition}]" if row.condition else ""
        edges.setdefault((row.source, row.dest), []).append(f"{row.trigger.value}{guard}")
    return edges


def fsm_svg() -> str:
    """The picture (an SVG document, text)."""
    places = _positions()
    edges = _edges()
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" '
        f'viewBox="0 0 {WIDTH} {HEIGHT}" font-family="DejaVu Sans, Arial, sans-serif" font-size="11">',
        "<title>gesture-supervisor state machine (drawn from supervisor/core/fsm.py)</title>",
        "<defs>"
        f'<marker id="arrow" viewBox="0 0 10 10" refX="9" refY="5" markerWidth="7" markerHeight="7" '
        f'orient="auto-start-reverse"><path d="M0,0 L10,5 L0,10 z" fill="{_COLOUR}"/></marker>'
        f'<marker id="arrow-estop" viewBox="0 0 10 10" refX="9" refY="5" markerWidth="7" markerHeight="7" '
        f'orient="auto-start-reverse"><path d="M0,0 L10,5 L0,10 z" fill="{_ESTOP_COLOUR}"/></marker>'
        "</defs>",
        f'<rect width="{WIDTH}" height="{HEIGHT}" fill="white"/>',
    ]
    # every straight arrow's segment first, so that labels can keep clear of the others
    ex, ey = places[State.ESTOP]
    boot = ((ex, ey + _BOX[1] / 2 + 70), (ex, ey + _BOX[1] / 2 + 4))  # the boot arrow, from below
    segments = [boot]
    placed: list[Box] = []  # the labels drawn so far: the next keep clear of them
    for (source, dest) in edges:
        a, b = places[source], places[dest]
        if not _blocked(a, b, places):
            segments.append(_segment(a, b, both_ways=(dest, source) in edges))
    for (source, dest), labels in edges.items():
        a, b = places[source], places[dest]
        out += _arrow(a, b, labels, both_ways=(dest, source) in edges, estop=dest is State.ESTOP,
                      bend=_blocked(a, b, places), places=list(places.values()), segments=segments,
                      placed=placed)  # fmt: skip
    (bx, by), (_, top) = boot
    out.append(f'<circle cx="{bx:.1f}" cy="{by:.1f}" r="6" fill="{_COLOUR}"/>')
    out.append(f'<line x1="{bx:.1f}" y1="{by - 6:.1f}" x2="{bx:.1f}" y2="{top:.1f}" '
               f'stroke="{_COLOUR}" stroke-width="1.4" marker-end="url(#arrow)"/>')  # fmt: skip
    out.append(f'<text x="{bx - 12:.1f}" y="{by + 4:.1f}" text-anchor="end" fill="{_COLOUR}">'
               "boot (cause startup)</text>")
    for state, (x, y) in places.items():
        colour = _ESTOP_COLOUR if state is State.ESTOP else _COLOUR
        out.append(f'<rect x="{x - _BOX[0] / 2:.1f}" y="{y - _BOX[1] / 2:.1f}" width="{_BOX[0]:.0f}" '
                   f'height="{_BOX[1]:.0f}" rx="12" fill="#eceff1" stroke="{colour}" stroke-width="2"/>')
        out.append(f'<text x="{x:.1f}" y="{y + 5:.1f}" text-anchor="middle" font-size="15" '
                   f'font-weight="bold" fill="{colour}">{escape(state.value)}</text>')  # fmt: skip
    out.append("</svg>")
    return "\n".join(out) + "\n"


Point = tuple[float, float]
Segment = tuple[Point, Point]
Box = tuple[float, float, float, float]  # left, top, right, bottom


def _shifted(a: Point, b: Point, both_ways: bool) -> tuple[Point, Point, float, float]:
    """The arrow's ends moved to its left when the pair has both directions, and that left."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    length = math.hypot(dx, dy)
    nx, ny = -dy / length, dx / length  # to the left of the direction of travel
    shift = _SIDE_OFFSET if both_ways else 0.0
    return (a[0] + nx * shift, a[1] + ny * shift), (b[0] + nx * shift, b[1] + ny * shift), nx, ny


def _segment(a: Point, b: Point, *, both_ways: bool) -> Segment:
    a2, b2, _, _ = _shifted(a, b, both_ways)
    return _border(a2, b2), _border(b2, a2)


def _text_box(labels: list[str], x: float, y: float, nx: float, ny: float) -> Box:
    """Roughly where :func:`_labels` puts the text: (left, top, right, bottom)."""
    width = max(len(label) for label in labels) * _CHAR_W
    anchor = "start" if nx > 0.2 else "end" if nx < -0.2 else "middle"
    left = x if anchor == "start" else x - width if anchor == "end" else x - width / 2
    block = (len(labels) - 1) * _LINE_H
    top = y - block / 2 if abs(ny) < 0.5 else (y + 4 if ny > 0 else y - block - 4)
    return left, top - 9, left + width, top + block + 3


def _crosses(box: Box, seg: Segment) -> bool:
    (x1, y1), (x2, y2) = seg
    for i in range(41):  # sampled: the picture is small and the test is exact enough for text
        x, y = x1 + (x2 - x1) * i / 40, y1 + (y2 - y1) * i / 40
        if box[0] - 2 <= x <= box[2] + 2 and box[1] - 2 <= y <= box[3] + 2:
            return True
    return False


def _collisions(box: Box, places: list[Point], segments: list[Segment], own: Segment, placed: list[Box]
                ) -> int:  # fmt: skip
    """How many things a label at ``box`` would overlap (off the canvas or on a state: many)."""
    if box[0] < 2 or box[1] < 2 or box[2] > WIDTH - 2 or box[3] > HEIGHT - 2:
        return 100
    if any(box[0] < cx + _BOX[0] / 2 + 4 and box[2] > cx - _BOX[0] / 2 - 4
           and box[1] < cy + _BOX[1] / 2 + 4 and box[3] > cy - _BOX[1] / 2 - 4 for cx, cy in places):
        return 100
    labels = sum(1 for p in placed if box[0] < p[2] + 4 and box[2] > p[0] - 4
                 and box[1] < p[3] + 2 and box[3] > p[1] - 2)  # fmt: skip
    return 10 * labels + sum(1 for seg in segments if seg != own and _crosses(box, seg))


def _arrow(a: Point, b: Point, labels: list[str], *, both_ways: bool, estop: bool, bend: bool,
           places: list[Point], segments: list[Segment], placed: list[Box]) -> list[str]:  # fmt: skip
    dx, dy = b[0] - a[0], b[1] - a[1]
    length = math.hypot(dx, dy)
    a2, b2, nx, ny = _shifted(a, b, both_ways)
    colour = _ESTOP_COLOUR if estop else _COLOUR
    marker = "arrow-estop" if estop else "arrow"
    if bend:  # around what is in the way, on the side away from the picture's centre
        mid = ((a2[0] + b2[0]) / 2, (a2[1] + b2[1]) / 2)
        away = 1.0 if (mid[0] - _CENTRE[0]) * nx + (mid[1] - _CENTRE[1]) * ny > 0 else -1.0
        control = (mid[0] + away * nx * length * 0.45, mid[1] + away * ny * length * 0.45)
        start, end = _border(a2, control), _border(b2, control)
        path = (f'<path d="M{start[0]:.1f},{start[1]:.1f} Q{control[0]:.1f},{control[1]:.1f} '
                f'{end[0]:.1f},{end[1]:.1f}" fill="none" stroke="{colour}" stroke-width="1.4" '
                f'marker-end="url(#{marker})"/>')  # fmt: skip
        # the curve's middle, and the label just outside it
        lx = 0.25 * start[0] + 0.5 * control[0] + 0.25 * end[0] + away * nx * 8
        ly = 0.25 * start[1] + 0.5 * control[1] + 0.25 * end[1] + away * ny * 8
        return [path, *_labels(labels, lx, ly, away * nx, away * ny, colour=colour)]
    start, end = _border(a2, b2), _border(b2, a2)
    lines = [f'<line x1="{start[0]:.1f}" y1="{start[1]:.1f}" x2="{end[0]:.1f}" y2="{end[1]:.1f}" '
             f'stroke="{colour}" stroke-width="1.4" marker-end="url(#{marker})"/>']  # fmt: skip
    # labels beside the arrow, where along it they are clear of every state's box and of the
    # other arrows: a pair's on the left of each direction (apart from the other direction's),
    # a single arrow's on its right first, else on its left
    own = (start, end)
    sides = [(nx, ny)] if both_ways else [(-nx, -ny), (nx, ny)]
    gaps = (14.0, 26.0) if both_ways else (8.0, 20.0, 36.0)
    candidates = [(fraction, sx, sy, gap) for gap in gaps for sx, sy in sides for fraction in _LABEL_AT]
    best: tuple[int, int] | None = None  # (collisions, candidate): the first clear one, else the fewest
    for i, (fraction, sx, sy, gap) in enumerate(candidates):
        lx = start[0] + (end[0] - start[0]) * fraction + sx * gap
        ly = start[1] + (end[1] - start[1]) * fraction + sy * gap
        hits = _collisions(_text_box(labels, lx, ly, sx, sy), places, segments, own, placed)
        if best is None or hits < best[0]:
            best = (hits, i)
        if hits == 0:
            break
    assert best is not None
    fraction, sx, sy, gap = candidates[best[1]]
    lx = start[0] + (end[0] - start[0]) * fraction + sx * gap
    ly = start[1] + (end[1] - start[1]) * fraction + sy * gap
    placed.append(_text_box(labels, lx, ly, sx, sy))
    return lines + _labels(labels, lx, ly, sx, sy, colour=colour)


def _labels(labels: list[str], x: float, y: float, nx: float, ny: float, *, colour: str) -> list[str]:
    """Text lines at (x, y), growing away from the arrow (its left is ``(nx, ny)``)."""
    anchor = "start" if nx > 0.2 else "end" if nx < -0.2 else "middle"
    block = (len(labels) - 1) * _LINE_H
    top = y - block / 2 if abs(ny) < 0.5 else (y + 4 if ny > 0 else y - block - 4)
    return [f'<text x="{x:.1f}" y="{top + i * _LINE_H + 4:.1f}" text-anchor="{anchor}" '
            f'fill="{colour}">{escape(label)}</text>' for i, label in enumerate(labels)]  # fmt: skip
