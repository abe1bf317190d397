"""The failsafe rules: one table, one row per input that can slow or stop the robot (pure).

Modelled on PX4's ``CHECK_FAILSAFE`` lines: each row is a condition over the tick's
:class:`~supervisor.core.observation.Observation` (declared as data, :class:`Condition`, so the
table can be listed and drawn: ``gesture-supervisor explain --rules``), the severity it demands
(ordered: the most severe active row wins) and how the stop it causes clears. Every row is
evaluated on every tick; a missing or stale input makes its row active (PX4 deliberately differs
here: it skips rules that were not evaluated).

Rows at :attr:`Severity.STOP` or above latch the core into ``estop``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum, StrEnum

from supervisor.core.observation import Observation
from supervisor.vocabulary import CommandAction, Fault


class Severity(IntEnum):
    """What a rule demands, ordered: a larger value wins."""

    NONE = 0
    SLOW = 1  # scale every twist down (warning zone)
    STOP = 2  # latched stop: zero velocity, drives quick-stop then disable (person in the protective zone)
    ESTOP = 3  # latched emergency stop: the same at the drives; only an operator's reset clears it

    @property
    def latches(self) -> bool:
        return self >= Severity.STOP

    @property
    def command(self) -> CommandAction:
        """The command sent while a latch of this severity is the most severe one."""
        return CommandAction.ESTOP if self is Severity.ESTOP else CommandAction.STOP


class ClearClass(StrEnum):
    """How the stop a rule caused clears (PX4's ``clearOn``)."""

    ON_RESET = "on_reset"  # only an accepted reset (operator)
    AUTO_AFTER_CLEAR_TIME = "auto_after_clear_time"  # by itself once inactive for the configured time
    WHEN_INACTIVE = "when_inactive"  # not latched: stops applying as soon as inactive


class Flag(StrEnum):
    """The boolean facts of an :class:`~supervisor.core.observation.Observation` a rule may test."""

    ESTOP_GESTURE = "estop_gesture"  # a gesture mapped to estop is held for its hold time
    REMOTE_ESTOP = "remote_estop"  # an e-stop request from the network this tick
    EVIDENCE_FRESH = "evidence_fresh"
    IN_PROTECTIVE_ZONE = "in_protective_zone"
    IN_WARNING_ZONE = "in_warning_zone"


@dataclass(frozen=True, slots=True)
class Condition:
    """When a rule is active, as data: while an edge reports ``fault``, or while ``flag`` is true
    (false when ``negated``). Neither: never (the ``startup`` row, raised only at boot)."""

    fault: Fault | None = None
    flag: Flag | None = None
    negated: bool = False

    def holds(self, observation: Observation) -> bool:
        if self.fault is not None:
            return self.fault in observation.faults
        if self.flag is not None:
            return bool(getattr(observation, self.flag.value)) is not self.negated
        return False

    def __str__(self) -> str:
        if self.fault is not None:
            return f"fault {self.fault.value} reported"
        if self.flag is not None:
            return ("not " if self.negated else "") + self.flag.value
        return "never (set at boot)"


@dataclass(frozen=True, slots=True)
class Rule:
    """One row of the failsafe table."""

    name: str  # the cause reported in events, commands and status
    condition: Condition
    severity: Severity
    clear: ClearClass
    description: str


def _fault(fault: Fault) -> Condition:
    return Condition(fault=fault)


def _is(flag: Flag) -> Condition:
    return Condition(flag=flag)


def _not(flag: Flag) -> Condition:
    return Condition(flag=flag, negated=True)


# The table. Order breaks ties between rows of equal severity (earlier wins as the reported cause).
RULES: tuple[Rule, ...] = (
    Rule("estop_gesture", _is(Flag.ESTOP_GESTURE), Severity.ESTOP, ClearClass.ON_RESET,
         "A gesture mapped to estop is held for its hold time."),
    Rule("remote_estop", _is(Flag.REMOTE_ESTOP), Severity.ESTOP, ClearClass.ON_RESET,
         "An e-stop request from the network (ROS 2 <namespace>/estop, std_msgs/Bool true)."),
    Rule("drive_fault", _fault(Fault.DRIVE_FAULT), Severity.ESTOP, ClearClass.ON_RESET,
         "A drive reports a fault (EMCY or statusword fault bit)."),
    Rule("drive_heartbeat_lost", _fault(Fault.DRIVE_HEARTBEAT_LOST), Severity.ESTOP, ClearClass.ON_RESET,
         "A drive's heartbeat is overdue."),
    Rule("drive_config", _fault(Fault.DRIVE_CONFIG), Severity.ESTOP, ClearClass.ON_RESET,
         "A drive was refused by its boot configuration (until a restart; a silent drive is "
         "reported as drive_heartbeat_lost first)."),
    Rule("bus_error", _fault(Fault.BUS_ERROR), Severity.ESTOP, ClearClass.ON_RESET,
         "The CAN bus is down, bus-off or refuses frames."),
    Rule("camera_stall", _fault(Fault.CAMERA_STALL), Severity.ESTOP, ClearClass.ON_RESET,
         "The camera delivered no frame within its timeout."),
    Rule("perception_error", _fault(Fault.PERCEPTION_ERROR), Severity.ESTOP, ClearClass.ON_RESET,
         "The perception pipeline (models) failed."),
    Rule("stale_evidence", _not(Flag.EVIDENCE_FRESH), Severity.ESTOP, ClearClass.ON_RESET,
         "No evidence yet, or the newest hands or person distances are older than "
         "control.evidence_stale_timeout_s."),
    Rule("startup", Condition(), Severity.ESTOP, ClearClass.ON_RESET,
         "The core boots latched; raised once by the constructor, never by a condition."),
    Rule("person_in_protective_zone", _is(Flag.IN_PROTECTIVE_ZONE), Severity.STOP,
         ClearClass.AUTO_AFTER_CLEAR_TIME,
         "A person is (or was last seen) inside the protective distance; clears by itself after "
         "proximity.auto_clear_after_s of empty zone when that is set, otherwise on reset."),
    Rule("person_in_warning_zone", _is(Flag.IN_WARNING_ZONE), Severity.SLOW, ClearClass.WHEN_INACTIVE,
         "A person is between the protective and the warning distance: twists are scaled down."),
)  # fmt: skip

RULES_BY_NAME: dict[str, Rule] = {rule.name: rule for rule in RULES}
STARTUP = RULES_BY_NAME["startup"]
PROXIMITY_STOP = RULES_BY_NAME["person_in_protective_zone"]


def evaluate(observation: Observation) -> tuple[Rule, ...]:
    """Every rule whose condition holds this tick, in table order."""
    return tuple(rule for rule in RULES if rule.condition.holds(observation))


def most_severe(rules: tuple[Rule, ...] | list[Rule]) -> Rule | None:
    """The rule that wins: highest severity, earliest in the table on a tie."""
    best: Rule | None = None
    for rule in sorted(rules, key=RULES.index):
        if best is None or rule.severity > best.severity:
            best = rule
    return best
