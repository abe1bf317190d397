"""What the ROS 2 topics carry, made from the loop's tick records (pure; no DDS import).

* ``gesture_commands``: :class:`CommandAnnouncer` turns a tick's events into one text per
  executed command: ``navigate <dir>`` (entering executing, and each new direction while
  executing), ``home``, ``stop`` (motion ended: stop gesture, hand lost, time limit, home
  reached), ``estop`` (any entry into e-stop), ``reset`` (an accepted reset).
* ``state`` and ``persons``: JSON in a ``std_msgs/String``. Chosen over a message type of our
  own because a stock ROS 2 install can echo, record and replay it (``ros2 topic echo``, rosbag)
  with no package built for it, and because fields can be added without breaking the DDS type
  match that a changed struct would. The price: no typed field access for rviz/plotjuggler; a
  consumer parses JSON. The field names are those of ``gesture-supervisor status --json``.
* ``diagnostics``: :func:`diagnostics` gives the ``diagnostic_msgs/DiagnosticStatus`` rows.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from supervisor.core.zones import ZoneDistances, effective_separation, zone_of
from supervisor.perception.degrade import describe
from supervisor.ros2.topics import Diagnostic, DiagnosticLevel
from supervisor.vocabulary import Event, Fault, PersonEvidence, StepResult, TickInputs

if TYPE_CHECKING:
    from supervisor.actuation.feedback import DriveFeedback

_MOTION_STATES = ("executing", "home")
DIAGNOSTIC_PREFIX = "gesture_supervisor"


class CommandAnnouncer:
    """gesture_commands texts from each tick's events, in order (see the module docstring)."""

    def __init__(self) -> None:
        self._navigating: str | None = None  # direction last announced in this executing phase

    def update(self, events: Iterable[Event]) -> list[str]:
        texts: list[str] = []
        for event in events:
            data = event.data
            if event.kind == "transition":
                self._navigating = None
                source, dest, cause = data.get("from"), data.get("to"), data.get("cause")
                if dest == "estop":
                    texts.append("estop")
                elif dest == "home":
                    texts.append("home")
                elif dest == "idle" and source == "estop" and cause == "reset":
                    texts.append("reset")
                elif dest == "idle" and source in _MOTION_STATES:
                    texts.append("stop")
            elif event.kind == "command" and data.get("action") == "navigate":
                direction = str(data.get("direction"))
                if direction != self._navigating:
                    self._navigating = direction
                    texts.append(f"navigate {direction}")
        return texts


def state_json(result: StepResult, inputs: TickInputs, now: float, wall_time: float) -> str:
    """The ``state`` message: state, active causes, speed scale, command, faults."""
    command = result.command
    return json.dumps(
        {
            "state": result.state.value,
            "causes": list(result.causes),
            "speed_scale": round(result.speed_scale, 3),
            "command": {
                "action": command.action.value,
                "direction": command.direction.value if command.direction else None,
                "linear": round(command.linear, 4) + 0.0,
                "angular": round(command.angular, 4) + 0.0,
                "cause": command.cause,
            },
            "faults": sorted(f.value for f in inputs.faults),
            "t": round(now, 3),
            "stamp": round(wall_time, 3),
        },
        separators=(",", ":"),
    )


def person_zone(person: PersonEvidence, zones: ZoneDistances) -> str:
    """``protective``, ``warning`` or ``clear``, judged as the core does (its uncertainty taken in,
    as for a fresh measurement)."""
    effective = effective_separation((person,), 0.0, zones)
    assert effective is not None  # one person in, one distance out
    return zone_of(effective, zones).value


def persons_json(inputs: TickInputs, zones: ZoneDistances, now: float, wall_time: float) -> str:
    """The ``persons`` message: every person in view at ``inputs.evidence_t``."""

    def finite(x: float) -> float | None:
        return round(x, 3) if math.isfinite(x) else None

    return json.dumps(
        {
            "persons": [
                {
                    "track_id": p.track_id,
                    "distance_m": finite(p.distance_m),
                    "uncertainty_m": finite(p.uncertainty_m),
                    "zone": person_zone(p, zones),
                }
                for p in inputs.persons
            ],
            "protective_m": round(zones.protective_m, 3),
            "warning_m": round(zones.warning_m, 3),
            "evidence_t": None if inputs.evidence_t is None else round(inputs.evidence_t, 3),
            "t": round(now, 3),
            "stamp": round(wall_time, 3),
        },
        separators=(",", ":"),
    )


@dataclass(frozen=True, slots=True)
class DaemonFacts:
    """What the diagnostics need beyond one tick record (gathered by the bridge, off the tick)."""

    loop_hz: float
    overruns: int
    bus_counters: dict[str, int]
    journal: dict[str, object] | None  # None: the journal is off or not part of this process
    dds: dict[str, int]
    perception: dict[str, object] | None = None  # the camera source's DegradeReport.as_dict()


def _row(level: DiagnosticLevel, part: str, message: str, hardware_id: str, **values: object) -> Diagnostic:
    return Diagnostic(
        level, f"{DIAGNOSTIC_PREFIX}: {part}", message, hardware_id,
        tuple((k, "" if v is None else str(v)) for k, v in values.items()),
    )  # fmt: skip


def diagnostics(
    feedback: DriveFeedback, inputs: TickInputs, now: float, facts: DaemonFacts, channel: str
) -> list[Diagnostic]:
    """One status per part: drives, bus, camera, perception, models, journal, loop, DDS."""
    ok, warn, error = DiagnosticLevel.OK, DiagnosticLevel.WARN, DiagnosticLevel.ERROR
    faults = inputs.faults
    reasons = {f.value: r for f, r in feedback.fault_reasons.items()}
    rows: list[Diagnostic] = []
    drive_fault = Fault.DRIVE_FAULT in faults or Fault.DRIVE_HEARTBEAT_LOST in faults
    for d in feedback.drives:
        level = error if drive_fault or d.heartbeat_age_s is None else ok
        message = reasons.get(Fault.DRIVE_FAULT.value) or reasons.get(Fault.DRIVE_HEARTBEAT_LOST.value) or (
            "no heartbeat yet" if d.heartbeat_age_s is None else "ok"
        )
        rows.append(_row(
            level, f"drive node {d.node_id}", message, f"{channel}/node{d.node_id}",
            nmt=d.nmt_state.name.lower() if d.nmt_state is not None else None,
            state=d.drive_state, statusword=d.statusword, velocity_actual=d.velocity_actual,
            heartbeat_age_s=None if d.heartbeat_age_s is None else round(d.heartbeat_age_s, 3),
        ))  # fmt: skip
    bus_bad = Fault.BUS_ERROR in faults
    rows.append(_row(
        error if bus_bad else ok, "can bus", reasons.get(Fault.BUS_ERROR.value, "ok"), channel,
        **{k: v for k, v in sorted(facts.bus_counters.items())},
    ))  # fmt: skip
    age = None if inputs.evidence_t is None else now - inputs.evidence_t
    if Fault.CAMERA_STALL in faults:
        camera = (error, reasons.get(Fault.CAMERA_STALL.value, "no frame within its timeout"))
    elif age is None:
        camera = (warn, "no evidence yet")
    else:
        camera = (ok, "ok")
    age_s = None if age is None else round(age, 3)
    rows.append(_row(camera[0], "camera", camera[1], "", evidence_age_s=age_s))
    degrade = facts.perception or {}
    behind = describe(degrade)
    shed = degrade.get("shed")
    values = {**degrade, "shed": ",".join(map(str, shed)) if isinstance(shed, list) else ""}
    rows.append(
        _row(warn if behind else ok, "perception", behind or "keeps up with the camera", "", **values)
    )
    models_bad = Fault.PERCEPTION_ERROR in faults
    rows.append(_row(error if models_bad else ok, "models",
                     reasons.get(Fault.PERCEPTION_ERROR.value, "ok") if models_bad else "ok", ""))
    journal = facts.journal
    if journal is None:
        rows.append(_row(ok, "journal", "not written by this process", ""))
    else:
        healthy = bool(journal.get("healthy"))
        rows.append(_row(ok if healthy else error, "journal",
                         "ok" if healthy else str(journal.get("last_error") or "cannot be written"),
                         str(journal.get("path", "")), **journal))  # fmt: skip
    rows.append(_row(ok, "control loop", "ok", "", loop_hz=round(facts.loop_hz, 1), overruns=facts.overruns))
    dds_bad = facts.dds.get("errors", 0) > 0 or facts.dds.get("dropped", 0) > 0
    incompatible = facts.dds.get("estop_incompatible_qos", 0) > 0
    message = ("an estop publisher with incompatible QoS cannot reach us" if incompatible
               else "errors or drops counted" if dds_bad else "ok")
    rows.append(_row(warn if dds_bad or incompatible else ok, "ros2", message, "", **facts.dds))
    return rows
