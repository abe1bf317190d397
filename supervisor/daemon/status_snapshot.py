"""The status snapshot the control socket serves: built by the tick, read by the socket thread.

The tick publishes a plain dict (every ``daemon.status_interval_s`` and on every event); the
socket thread only ever copies the newest one, under a lock, and never touches the core.
"""

from __future__ import annotations

import math
import threading
from typing import TYPE_CHECKING

from supervisor.actuation.kinematics import BaseGeometry
from supervisor.vocabulary import State

if TYPE_CHECKING:
    from supervisor.daemon.tick_metrics import TickMetrics
    from supervisor.runtime.control_loop import ControlLoop, TickRecord


class StatusBoard:
    """The newest snapshot, thread-safe. Boots as ``estop (startup)`` until the first tick."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._snapshot: dict[str, object] = {"state": State.ESTOP.value, "cause": "startup"}
        self._last_t = -math.inf
        self.failed: str | None = None  # why the last publish failed; the snapshot is stale then

    def due(self, now: float, interval_s: float) -> bool:
        """True when the last snapshot is ``interval_s`` old (the tick also publishes on events)."""
        return now - self._last_t >= interval_s

    def get(self) -> dict[str, object]:
        """A copy of the newest snapshot (socket thread)."""
        with self._lock:
            return dict(self._snapshot)

    def publish(
        self, record: TickRecord, loop: ControlLoop | None, last_cause: str | None, rates: TickMetrics
    ) -> None:
        """Build the snapshot of one finished tick (tick-path)."""
        self._last_t = record.now
        result = record.result
        command = result.command
        inputs = record.inputs
        snapshot: dict[str, object] = {
            "state": result.state.value,
            # latched: what latched it (as STATUS= says; `faults` has what is active now);
            # otherwise the most severe active cause (a slow-down), if any
            "cause": last_cause if result.state is State.ESTOP and last_cause else (
                result.causes[0] if result.causes else None),
            "causes": list(result.causes),
            "blocking": list(result.blocking),  # what a reset is refused for now
            "evidence_age_s": _age(record.now, inputs.evidence_t),
            "persons_age_s": _age(record.now, inputs.persons_t),
            "faults": sorted(f.value for f in inputs.faults),
            "fault_reasons": {f.value: r for f, r in record.feedback.fault_reasons.items()},
            "command": {
                "action": command.action.value, "linear": command.linear, "angular": command.angular,
                "direction": command.direction.value if command.direction else None,
            },
            "speed_scale": round(result.speed_scale, 3),
            "persons": [
                {"distance_m": round(p.distance_m, 2), "uncertainty_m": round(p.uncertainty_m, 2)}
                for p in inputs.persons
            ],
            "drives": {
                f"node{d.node_id}": {
                    "nmt": d.nmt_state.name.lower() if d.nmt_state is not None else None,
                    "state": str(d.drive_state) if d.drive_state is not None else None,
                    "heartbeat_age_s": None if d.heartbeat_age_s is None else round(d.heartbeat_age_s, 3),
                }
                for d in record.feedback.drives
            },
            "pose": None if record.feedback.odometry is None else {
                "x_m": round(record.feedback.odometry.x, 3), "y_m": round(record.feedback.odometry.y, 3),
                "theta_rad": round(record.feedback.odometry.theta, 3),
            },
            "wheels": _wheels(record, loop),
            "rates": {
                "loop_hz": round(rates.loop_rate.rate, 1),
                "frame_hz": round(rates.frame_rate.rate, 1),
                "overruns": loop.overruns if loop is not None else 0,
            },
            "bus": dict(loop.drives.counters) if loop is not None else {},
        }  # fmt: skip
        with self._lock:
            self._snapshot = snapshot


def _age(now: float, t: float | None) -> float | None:
    """Seconds since ``t`` (``None``: never seen; infinite ages are ``None`` too: JSON has no inf)."""
    if t is None or not math.isfinite(t):
        return None
    return round(now - t, 3)


def _wheels(record: TickRecord, loop: ControlLoop | None) -> dict[str, object] | None:
    """What the drives report turning (velocity actual, counts/s) and the body twist it makes."""
    if loop is None:
        return None
    can_cfg = loop.config.can
    speeds = {d.node_id: d.velocity_actual for d in record.feedback.drives}
    left, right = speeds.get(can_cfg.left_node_id), speeds.get(can_cfg.right_node_id)
    if left is None or right is None:
        return None
    linear, angular = BaseGeometry.from_config(can_cfg).body_twist(left, right)
    return {"left_counts_s": left, "right_counts_s": right,
            "linear_mps": round(linear, 3), "angular_radps": round(angular, 3)}  # fmt: skip
