"""Why the robot is held, in numbers: what ``status`` and a refused ``reset`` say first.

The core names the stopping rules active now, most severe first (``blocking`` in the status
snapshot): the first is what a reset is refused for. Each gets what holds it from the snapshot
(socket thread, no core access): a fault's reason, the age of the evidence and, when perception
is behind the camera, its numbers and whether the CPU is short ("evidence 0.8 s old: perception
CPU short (load 9.1 on 2 cores), behind the camera: frame p99 240 ms, 35 % of frames dropped").
"""

from __future__ import annotations

import os
from typing import Any

from supervisor.perception.degrade import describe

_STALE = "stale_evidence"
_ZONE = "person_in_protective_zone"


def perception_section(source: object) -> dict[str, Any] | None:
    """The camera source's counters, its degrade report and the machine's load (socket thread)."""
    stats_fn = getattr(source, "stats", None)
    if not callable(stats_fn):
        return None
    stats = stats_fn()
    degrade = getattr(stats, "degrade", None)
    latency = getattr(stats, "last_latency_s", None)
    return {
        "frames": getattr(stats, "frames", 0),
        "processed": getattr(stats, "processed", 0),
        "dropped": getattr(stats, "dropped", 0),
        "errors": getattr(stats, "errors", 0),
        "latency_ms": None if latency is None else round(latency * 1000, 1),
        "degrade": None if degrade is None else degrade.as_dict(),
        "load_1m": round(os.getloadavg()[0], 1),
        "cores": os.cpu_count() or 1,
    }


def perception_text(perception: dict[str, Any] | None) -> str | None:
    """ "perception behind the camera, CPU short (...): frame p99 ..." or ``None`` when it keeps up."""
    described = describe(perception.get("degrade") or {}) if perception else None
    if perception is None or described is None:
        return None
    load, cores = perception.get("load_1m"), perception.get("cores") or 1
    cpu = (
        f"CPU short (load {load} on {cores} cores), "
        if isinstance(load, int | float) and load >= cores
        else ""
    )
    return f"perception {cpu}{described}"


def _stale_text(snapshot: dict[str, Any], perception: str | None) -> str:
    ages = {"evidence": snapshot.get("evidence_age_s"), "person distances": snapshot.get("persons_age_s")}
    if ages["evidence"] is None:
        text = "no evidence yet"
    else:
        what, age = max(((k, v) for k, v in ages.items() if v is not None), key=lambda kv: kv[1])
        text = f"{what} {age:.1f} s old"
    if "camera_stall" in (snapshot.get("faults") or []):
        return f"{text}: the camera delivers no frames"
    return f"{text}: {perception}" if perception else text


def why(cause: str, snapshot: dict[str, Any], perception: str | None) -> str | None:
    """What holds ``cause`` now, or ``None`` when the snapshot has nothing to add."""
    if cause == _STALE:
        return _stale_text(snapshot, perception)
    if cause == _ZONE:
        distances = [
            p.get("distance_m") for p in snapshot.get("persons") or [] if p.get("distance_m") is not None
        ]
        return f"nearest person {min(distances)} m" if distances else None
    reason = (snapshot.get("fault_reasons") or {}).get(cause)
    return str(reason) if reason else None


def blocking_lines(snapshot: dict[str, Any]) -> list[str]:
    """Each blocking cause with what holds it, most severe first: ``cause (why)``."""
    perception = perception_text(snapshot.get("perception"))
    lines = []
    for cause in snapshot.get("blocking") or []:
        detail = why(cause, snapshot, perception)
        lines.append(f"{cause} ({detail})" if detail else cause)
    return lines


__all__ = ["blocking_lines", "perception_section", "perception_text", "why"]
