"""The supervisor's heartbeats as the control loop can really send them. Pure.

The NMT heartbeat (0x700 + ``can.supervisor_node_id``, what the drives' consumer heartbeat
watches) and the DBC SupervisorHeartbeat go out from the tick, phase-locked to their configured
period: their mean interval is the period, with no drift, but each one leaves in the first tick
at or after its due time. So a period that is not a whole number of control periods has
intervals up to one control period longer, and a period shorter than a control period cannot be
kept at all (refused). The window checks here use that worst interval, not the configured period.
"""

from __future__ import annotations

import math

from supervisor.config.can import CanConfig

_EPS = 1e-9

Loc = tuple[str | int, ...]


def worst_interval_s(period_s: float, tick_s: float) -> float:
    """The longest interval between two heartbeats of ``period_s`` sent from ticks of ``tick_s``."""
    return math.ceil(period_s / tick_s - _EPS) * tick_s


def heartbeat_conflicts(can: CanConfig, tick_s: float) -> list[tuple[Loc, str, tuple[Loc, ...]]]:
    """(YAML path, what is wrong, the other settings involved) per heartbeat that cannot be kept."""
    rate: Loc = ("control", "rate_hz")
    out: list[tuple[Loc, str, tuple[Loc, ...]]] = []
    for name in ("nmt_heartbeat_period_s", "supervisor_heartbeat_period_s"):
        period = getattr(can, name)
        if period < tick_s - _EPS:
            out.append((("can", name), f"{period:g} s cannot be kept: the control loop sends at most once "
                        f"a tick ({tick_s:g} s, 1 / control.rate_hz)", (rate,)))  # fmt: skip
    worst = worst_interval_s(can.nmt_heartbeat_period_s, tick_s)
    for side, setup in (("left", can.left_drive), ("right", can.right_drive)):
        if 0 < setup.consumer_heartbeat_ms < 2000 * worst - _EPS:
            out.append((
                ("can", f"{side}_drive", "consumer_heartbeat_ms"),
                f"{setup.consumer_heartbeat_ms} ms must hold two NMT heartbeats as the loop sends them: "
                f"nmt_heartbeat_period_s {can.nmt_heartbeat_period_s:g} s goes out at intervals of up to "
                f"{worst:g} s on {tick_s:g} s ticks (at least {math.ceil(2000 * worst - _EPS)} ms)",
                (("can", "nmt_heartbeat_period_s"), rate),
            ))
    return out
