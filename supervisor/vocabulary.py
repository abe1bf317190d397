"""The shared vocabulary: the values every layer speaks (bottom layer; imports no other
supervisor module).

Gestures, pointing directions, gesture-map actions, faults, states, the evidence the edges
produce and the decisions the core returns.

Everything the core reads arrives as a :class:`TickInputs`; everything it decides leaves as a
:class:`StepResult`. All are frozen value objects so that a tick can be logged, replayed and
compared. Times are seconds on one monotonic clock chosen by the edge that builds the inputs;
the core never reads a clock.

Naming rule (PX4 ``FailsafeFlags``): a fault flag that is *absent* means healthy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum


class Gesture(StrEnum):
    """Hand shapes the classifier can report."""

    OPEN_PALM = "open_palm"
    FIST = "fist"
    POINTING = "pointing"
    THUMBS_UP = "thumbs_up"
    PEACE = "peace"
    UNKNOWN = "unknown"  # any other hand shape; never mapped to an action


class Direction(StrEnum):
    """Pointing sectors in image terms: N is up in the image, E is image right."""

    N = "N"
    NE = "NE"
    E = "E"
    SE = "SE"
    S = "S"
    SW = "SW"
    W = "W"
    NW = "NW"

    @property
    def angle_deg(self) -> float:
        """Centre angle of the sector, counter-clockwise from image right (E = 0, N = 90)."""
        return _DIRECTION_ANGLES[self]

    @classmethod
    def from_angle(cls, angle_deg: float) -> Direction:
        """Sector whose 45° wedge contains ``angle_deg`` (counter-clockwise from image right)."""
        index = round((angle_deg % 360.0) / 45.0) % 8
        return _DIRECTIONS_CCW[index]


_DIRECTIONS_CCW = (
    Direction.E,
    Direction.NE,
    Direction.N,
    Direction.NW,
    Direction.W,
    Direction.SW,
    Direction.S,
    Direction.SE,
)
_DIRECTION_ANGLES = {d: 45.0 * i for i, d in enumerate(_DIRECTIONS_CCW)}


class Fault(StrEnum):
    """Faults reported by the edges. Each one, while present, keeps the robot stopped."""

    CAMERA_STALL = "camera_stall"
    PERCEPTION_ERROR = "perception_error"
    BUS_ERROR = "bus_error"
    DRIVE_HEARTBEAT_LOST = "drive_heartbeat_lost"
    DRIVE_FAULT = "drive_fault"
    DRIVE_CONFIG = "drive_config"  # a drive refused at boot (identity, SDO, missing object, no dead-man)


# Faults that mean the drives cannot be commanded (yet): the daemon is not ready while one is present.
DRIVE_FAULTS = frozenset({Fault.BUS_ERROR, Fault.DRIVE_FAULT, Fault.DRIVE_HEARTBEAT_LOST})


class State(StrEnum):
    """Controller states (the ``transitions`` machine's state names)."""

    IDLE = "idle"
    CONFIRMING = "confirming"
    EXECUTING = "executing"
    HOME = "home"
    ESTOP = "estop"


class GestureAction(StrEnum):
    """What a gesture may be mapped to in the gesture map (``gestures.<name>.action``).

    Not to be confused with :class:`CommandAction` (what the drives are told this tick) or the
    failsafe rules' ``Severity`` (how hard a rule stops).
    """

    ESTOP = "estop"  # latched emergency stop
    STOP = "stop"  # controlled stop back to idle
    HOME = "home"  # drive back to the start pose
    NAVIGATE = "navigate"  # body-frame twist per pointing direction
    RESET = "reset"  # request to clear a latched e-stop
    NONE = "none"  # recognised, deliberately does nothing


class CommandAction(StrEnum):
    """What the actuation layer is told to do this tick (``MotionCommand.action``)."""

    NAVIGATE = "navigate"  # follow (linear, angular)
    HOME = "home"  # follow (linear, angular) computed by the homing controller
    STOP = "stop"  # zero velocity: drives quick-stop, then are disabled (idle, or a STOP latch)
    ESTOP = "estop"  # the same at the drives, for a latched e-stop


@dataclass(frozen=True, slots=True)
class HandEvidence:
    """The operator's hand as the perception pipeline (after smoothing) sees it."""

    gesture: Gesture
    confidence: float  # 0..1, calibrated-ish: low on ambiguous shapes
    direction: Direction | None = None  # only for POINTING
    angle_deg: float | None = None  # continuous pointing angle, CCW from image right
    handedness: str | None = None  # "Left" / "Right" as MediaPipe names it


@dataclass(frozen=True, slots=True)
class PersonEvidence:
    """One person in view, distance measured from the robot's camera."""

    distance_m: float
    uncertainty_m: float = 0.0  # one standard deviation
    track_id: int | None = None


@dataclass(frozen=True, slots=True)
class Pose2D:
    """Planar pose of the robot base in its odometry frame (metres, radians)."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0

    def distance_to(self, other: Pose2D) -> float:
        return math.hypot(self.x - other.x, self.y - other.y)

    def moved(self, distance: float, turn: float) -> Pose2D:
        """The pose after ``distance`` metres along an arc that turns the heading by ``turn`` rad.

        Exact for a differential base whose wheels keep their speeds over the step; the one pose
        integrator of the project (wheel odometry, the ideal base of ``simulate``).
        """
        theta = self.theta + turn
        if abs(turn) < 1e-9:
            x, y = self.x + distance * math.cos(self.theta), self.y + distance * math.sin(self.theta)
            return Pose2D(x, y, wrap_angle(theta))
        radius = distance / turn
        return Pose2D(
            self.x + radius * (math.sin(theta) - math.sin(self.theta)),
            self.y - radius * (math.cos(theta) - math.cos(self.theta)),
            wrap_angle(theta),
        )


# Timers compare differences of float times; periods that are multiples of the tick must fire on
# that tick although sums of float ticks (1/30 s, 0.02 s steps) fall a hair short.
TIME_EPS = 1e-9


def elapsed(since: float, now: float, duration: float) -> bool:
    """True once ``duration`` seconds have passed since ``since`` (up to float rounding).

    The one tolerant timer of the project (core holds and timeouts, drive and bus periods).
    """
    return now - since >= duration - TIME_EPS


def wrap_angle(angle: float) -> float:
    """``angle`` in (-pi, pi]."""
    wrapped = math.atan2(math.sin(angle), math.cos(angle))
    return math.pi if wrapped == -math.pi else wrapped


@dataclass(frozen=True, slots=True)
class Evidence:
    """What the edges saw and were asked at one moment: the fields a sample and a tick share.

    ``evidence_t`` is the capture time of the newest perception result (hand and persons); the
    core compares it with ``now`` to detect stale evidence, and ``None`` (nothing seen yet) counts
    as stale. ``persons`` is every person in view at ``persons_t``: the capture time of the frame
    the pose model last finished, which can be older than ``evidence_t`` when the pose cannot keep
    up with the hands (``None``: the same as ``evidence_t``). Old persons are stale evidence too.
    """

    evidence_t: float | None = None
    hand: HandEvidence | None = None
    persons: tuple[PersonEvidence, ...] = ()
    persons_t: float | None = None
    faults: frozenset[Fault] = frozenset()
    reset_requested: bool = False  # an operator's reset (socket, panel, or scripted by a scenario)


@dataclass(frozen=True, slots=True)
class EvidenceSample(Evidence):
    """Newest perception evidence, as an evidence source (scenario, evidence log, camera pipeline)
    hands it to the control loop once per tick; the loop adds drive feedback and builds the
    :class:`TickInputs`.
    """

    finished: bool = False  # a finite source (file, scenario) has nothing more to give


@dataclass(frozen=True, slots=True)
class TickInputs(Evidence):
    """Everything the core knows at one tick: the evidence (the drives' faults joined to its
    faults), the odometry and a remote e-stop request."""

    odometry: Pose2D | None = None
    remote_estop: bool = False  # an e-stop request from the network (ROS 2 estop topic) this tick


@dataclass(frozen=True, slots=True)
class MotionCommand:
    """The core's decision for the drives. Motion only when ``action`` is NAVIGATE or HOME."""

    action: CommandAction
    linear: float = 0.0  # m/s, body frame, forward positive
    angular: float = 0.0  # rad/s, counter-clockwise positive
    direction: Direction | None = None
    speed_scale: float = 1.0  # already applied to linear/angular
    cause: str | None = None

    @property
    def is_motion(self) -> bool:
        return self.linear != 0.0 or self.angular != 0.0


@dataclass(frozen=True, slots=True)
class Event:
    """Something worth logging: a transition, a command change, a fault, a reset."""

    t: float
    kind: str  # "transition" | "command" | "fault" | "fault_cleared" | "reset" | ...
    data: dict[str, object] = field(default_factory=dict)

    def as_dict(self) -> dict[str, object]:
        return {"t": round(self.t, 3), "kind": self.kind, **self.data}


@dataclass(frozen=True, slots=True)
class StepResult:
    """What one call of the core's ``step`` returns."""

    state: State
    command: MotionCommand
    events: tuple[Event, ...] = ()
    speed_scale: float = 1.0
    causes: tuple[str, ...] = ()  # active stop causes, most severe first
    # the stopping rules active now, most severe first: what a reset is refused for
    blocking: tuple[str, ...] = ()
