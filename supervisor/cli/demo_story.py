"""The ``demo``'s default output: the story of the run, one line per thing a person would notice.

What the camera saw (``sees pointing N (0.95): navigate after 1.0 s``), one narrative line per
transition (``pointing N held 1.0 s -> navigate``), each command in m/s and rad/s with the wheel
targets the drives were sent (raw counts/s next to the twist they decode back to), the drives'
power state when both agree, and the boot and shutdown explained. The frame-by-frame CAN dump is
``--frames`` (:class:`FramePrinter`).
"""

from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING

from supervisor.actuation import canopen_frames as co
from supervisor.actuation.cia402 import DriveState
from supervisor.config.gestures import GesturesConfig
from supervisor.vocabulary import Gesture, GestureAction, HandEvidence, Pose2D

if TYPE_CHECKING:
    import can

    from supervisor.actuation.frame_names import FrameDescriber
    from supervisor.actuation.kinematics import BaseGeometry
    from supervisor.runtime.control_loop import Clock, TickRecord

VALUE_PRINT_GAP_S = 0.5  # a value that keeps moving (homing) is printed at most this often
HOMING_PRINT_GAP_S = 2.0
# why a state was left, for the causes that are not a gesture (the gestures are narrated from the map)
CAUSE_STORY = {
    "reset": "reset accepted",
    "home_reached": "home reached: stopped at the start pose",
    "hand_lost": "hand lost: stop",
    "gesture_released": "gesture released: stop",
    "max_duration": "maximum motion duration reached: stop",
    "estop_gesture": "e-stop gesture: latched, drives quick-stopped",
}
# drive power states worth a line: the drives are powered for motion, or they are stopped and off
_TOLD_DRIVE_STATES = (DriveState.OPERATION_ENABLED, DriveState.SWITCH_ON_DISABLED, DriveState.FAULT)


class Timeline:
    """Seconds since the first line, never going backwards (the shutdown frames come after the last tick)."""

    def __init__(self, clock: Clock) -> None:
        self._clock = clock
        self._t0: float | None = None
        self._last = 0.0

    def t(self, now: float | None = None) -> float:
        now = self._clock.now() if now is None else now
        if self._t0 is None:
            self._t0 = now
        self._last = max(self._last, now - self._t0)
        return self._last

    def line(self, text: str, now: float | None = None) -> None:
        print(f"{self.t(now):7.3f}  {text}")


def describe_hand(hand: HandEvidence | None) -> str:
    if hand is None:
        return "no hand"
    direction = f" {hand.direction.value}" if hand.direction is not None else ""
    return f"{hand.gesture.value}{direction} ({hand.confidence:.2f})"


def gesture_meaning(gestures: GesturesConfig, hand: HandEvidence) -> str:
    """What the map does with this hand: ``navigate after 1.0 s``, ``estop at once``, ``nothing``."""
    binding = gestures.binding(hand.gesture)
    if binding is None or binding.action is GestureAction.NONE:
        return "mapped to nothing, ignored"
    if hand.confidence < binding.min_confidence:
        return f"below its minimum confidence {binding.min_confidence:.2f}, ignored"
    direction = hand.direction if hand.gesture is Gesture.POINTING else None
    if direction is not None and gestures.pointing.directions.get(direction) == "disabled":
        return f"direction {direction.value} disabled, ignored"
    when = "at once" if binding.hold_s == 0 else f"after {binding.hold_s:.1f} s"
    return f"{binding.action.value} {when}"


def format_pose(pose: Pose2D | None) -> str:
    if pose is None:
        return "pose unknown (no odometry yet)"
    return f"pose x={pose.x:+.3f} m y={pose.y:+.3f} m theta={pose.theta:+.3f} rad"


class StoryPrinter:
    """Loop observer and bus tap that tells the run's story (see the module docstring)."""

    def __init__(self, gestures: GesturesConfig, geometry: BaseGeometry, nodes: tuple[int, int],
                 timeline: Timeline) -> None:  # fmt: skip
        self._gestures = gestures
        self._geometry = geometry
        self._nodes = nodes  # left, right
        self._tl = timeline
        self._hand: HandEvidence | None = None
        self._targets: dict[int, int] = {}
        self._told_targets: tuple[int, int] = (0, 0)
        self._previous_targets: tuple[int, int] | None = None
        self._told_targets_t = float("-inf")
        self._told_command: tuple[object, float] = (None, float("-inf"))
        self._drive_state: DriveState | None = None
        self._last_record: TickRecord | None = None

    # --- bus tap: the wheel targets actually sent ------------------------------------------
    def on_message_received(self, msg: can.Message) -> None:
        if msg.is_rx or (msg.arbitration_id & 0x780) != co.PDO_COB_BASE[co.Pdo.RPDO1]:
            return
        rpdo = co.decode_rpdo1(bytes(msg.data))
        if rpdo is not None:
            self._targets[msg.arbitration_id & 0x7F] = rpdo.target_velocity

    # --- loop observer ---------------------------------------------------------------------
    def on_tick(self, record: TickRecord) -> None:
        if self._last_record is None:
            self._boot(record)
        self._last_record = record
        now = record.now
        hand = record.sample.hand if record.sample.evidence_t is not None else None
        if _hand_key(hand) != _hand_key(self._hand):
            self._hand = hand
            meaning = "" if hand is None else f": {gesture_meaning(self._gestures, hand)}"
            self._tl.line(f"sees {describe_hand(hand)}{meaning}", now)
        self._drives(record)
        # transition, reset and command: at most one each per tick (faults may be several)
        events = {e.kind: e.data for e in record.result.events}
        cleared = [str(e.data.get("cause")) for e in record.result.events if e.kind == "fault_cleared"]
        if cleared and record.index > 0:
            self._tl.line(f"cleared: {', '.join(cleared)}", now)
        transition = events.get("transition")
        told_cause = (transition or {}).get("cause")  # the boot line and the transition's line say it
        for event in record.result.events:
            if event.kind == "fault" and record.index > 0 and event.data.get("cause") != told_cause:
                self._tl.line(f"fault: {event.data.get('cause')} ({event.data.get('severity')})", now)
        reset = events.get("reset")
        if reset is not None and not reset.get("accepted"):
            self._tl.line(f"reset ({reset.get('source')}) refused: {reset.get('reason')}", now)
        if transition is not None:
            self._tl.line(self._narrate(transition, reset), now)
        command = events.get("command")
        moves = command is not None and command.get("action") in ("navigate", "home")
        if command is not None and record.index > 0 and (transition is None or moves):
            self._command(command, now)  # a stop or e-stop command is already in its transition's line
        self._wheels(now, record.result.state.value == "home")

    def _boot(self, record: TickRecord) -> None:
        now = record.now
        causes = list(record.result.causes)
        others = [c for c in causes if c != "startup"]
        also = f"; also active until drives and evidence arrive: {', '.join(others)}" if others else ""
        state = record.result.state.value
        self._tl.line(f"boots latched: {state} (startup: every start needs a deliberate reset){also}", now)

    def _narrate(self, transition: dict[str, object], reset: dict[str, object] | None) -> str:
        src, dst, cause = transition.get("from"), transition.get("to"), str(transition.get("cause"))
        head = f"{src} -> {dst}: "
        hand = self._hand
        binding = self._gestures.binding(hand.gesture) if hand is not None else None
        if cause in ("gesture_seen", "hold_elapsed") and hand is not None and binding is not None:
            direction = f" {hand.direction.value}" if hand.direction is not None else ""
            if cause == "gesture_seen":
                return head + f"{hand.gesture.value}{direction} must be held {binding.hold_s:.1f} s to act"
            action = binding.action.value
            return head + f"{hand.gesture.value}{direction} held {binding.hold_s:.1f} s -> {action}"
        if cause == "estop_gesture" and hand is not None:
            return head + f"{hand.gesture.value} -> estop: latched at once, drives quick-stopped"
        if cause == "reset" and reset is not None:
            by = "operator request (`reset`, panel)" if reset.get("source") == "request" else "thumbs_up held"
            if reset.get("source") == "gesture" and (b := self._gestures.binding(Gesture.THUMBS_UP)):
                by = f"thumbs_up held {b.hold_s:.1f} s"
            cleared = ", ".join(str(c) for c in reset.get("cleared") or []) or "-"  # type: ignore[attr-defined]
            return head + f"reset by {by}, cleared {cleared}; a reset never restarts motion"
        return head + CAUSE_STORY.get(cause, cause)

    def _command(self, data: dict[str, object], now: float) -> None:
        action = data.get("action")
        key = (action, data.get("direction"))
        gap = HOMING_PRINT_GAP_S if action == "home" else VALUE_PRINT_GAP_S
        if key == self._told_command[0] and self._tl.t(now) - self._told_command[1] < gap:
            return
        self._told_command = (key, self._tl.t(now))
        if action in ("navigate", "home"):
            direction = f" {data['direction']}" if data.get("direction") else ""
            linear, angular = float(data.get("linear", 0.0)), float(data.get("angular", 0.0))  # type: ignore[arg-type]
            scale = float(data.get("speed_scale", 1.0))  # type: ignore[arg-type]
            scaled = f" x{scale:.2f}" if scale != 1.0 else ""
            self._tl.line(f"command {action}{direction}: {linear:+.2f} m/s {angular:+.2f} rad/s{scaled}", now)
        else:
            self._tl.line(f"command {action} ({data.get('cause', '-')})", now)

    def _wheels(self, now: float, homing: bool) -> None:
        # the drives' acceleration limit ramps the targets tick by tick: tell where a ramp ends
        # (the same pair two ticks running), and while homing steers at most every few seconds
        left, right = self._nodes
        if left not in self._targets or right not in self._targets:
            return
        pair = (self._targets[left], self._targets[right])
        steady, self._previous_targets = pair == self._previous_targets, pair
        t = self._tl.t(now)
        due = homing and self._told_targets != (0, 0) and t - self._told_targets_t >= HOMING_PRINT_GAP_S
        if pair == self._told_targets or not (steady or due):
            return
        self._told_targets, self._told_targets_t = pair, t
        linear, angular = self._geometry.body_twist(*pair)
        self._tl.line(
            f"wheels: left {pair[0]:+d} right {pair[1]:+d} counts/s = {linear:+.2f} m/s {angular:+.2f} rad/s",
            now,
        )

    def _drives(self, record: TickRecord) -> None:
        states = {d.drive_state for d in record.feedback.drives}
        if len(states) != 1 or len(record.feedback.drives) < 2:
            return
        (state,) = states
        if state is None or state == self._drive_state or state not in _TOLD_DRIVE_STATES:
            return
        first = self._drive_state is None
        self._drive_state = state
        if first and state is DriveState.SWITCH_ON_DISABLED:
            self._tl.line("drives: both answer (heartbeat, TPDOs), power off until motion", record.now)
        elif state is DriveState.OPERATION_ENABLED:
            self._tl.line("drives: operation_enabled (CiA 402: shutdown, switch on, enable)", record.now)
        else:
            self._tl.line(f"drives: {state.value}, {format_pose(record.feedback.odometry)}", record.now)

    def shutdown(self) -> None:
        """After the loop ended: what the closing EStop and quick-stop frames mean."""
        record = self._last_record
        if record is None:
            return
        self._tl.line(
            f"scenario over: the daemon stopped as on SIGTERM, with quick stop and EStop (cause shutdown) "
            f"frames so the drives hold still without it; the core's last state: {record.result.state.value}"
        )


def _hand_key(hand: HandEvidence | None) -> tuple[object, ...] | None:
    return None if hand is None else (hand.gesture, hand.direction)


class FramePrinter:
    """``--frames``: every frame decoded by the DBC and CANopen names (a periodic frame when its
    content changes, at most every half second while only its values move; ``--all-frames``: all)."""

    def __init__(self, describer: FrameDescriber, timeline: Timeline, *, all_frames: bool = False,
                 show: bool = True) -> None:  # fmt: skip
        self._describer = describer
        self._tl = timeline
        self._all = all_frames
        self._show = show
        self._last: dict[str, tuple[str, str, float]] = {}  # kind -> (content, major, printed at)
        self.counts: Counter[str] = Counter()

    def on_message_received(self, msg: can.Message) -> None:
        d = self._describer.describe(msg.arbitration_id, bytes(msg.data))
        direction = "RX" if msg.is_rx else "TX"
        key = f"{direction} {d.kind}"
        self.counts[key] += 1
        if not self._show:
            return
        t = self._tl.t()
        major = d.content.split(",")[0]
        last = self._last.get(key)
        changed = last is None or last[0] != d.content
        due = last is None or last[1] != major or t - last[2] >= VALUE_PRINT_GAP_S
        quiet = d.kind.startswith("SDO")  # the boot configuration: one line per drive instead
        if self._all or (changed and due and not quiet):
            self._last[key] = (d.content, major, t)
            self._tl.line(f"{direction} 0x{msg.arbitration_id:03X} {d.text}")
