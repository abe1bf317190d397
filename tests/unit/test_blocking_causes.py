"""What `status` and a refused `reset` say first: each blocking cause with what holds it, and
for stale evidence whether perception is behind and the CPU short, in numbers."""

from __future__ import annotations

from typing import Any

from supervisor.daemon.blocking import blocking_lines, perception_text

BEHIND: dict[str, Any] = {
    "level": 4, "max_level": 6, "shed": ["far", "close_up", "zoom_out", "second_look"], "behind": True,
    "at_floor": False, "drop_fraction": 0.35, "latency_p90_ms": 180.0, "latency_p99_ms": 240.0,
    "fps_in": 30.0, "changes": 4,
}  # fmt: skip


def snapshot(**changes: Any) -> dict[str, Any]:
    base: dict[str, Any] = {
        "blocking": ["stale_evidence"], "evidence_age_s": 0.8, "persons_age_s": 0.3, "faults": [],
        "fault_reasons": {}, "persons": [],
        "perception": {"degrade": BEHIND, "load_1m": 9.1, "cores": 2},
    }  # fmt: skip
    return {**base, **changes}


def test_stale_evidence_says_its_age_and_that_perception_is_behind_because_the_cpu_is_short() -> None:
    (line,) = blocking_lines(snapshot())
    assert line.startswith("stale_evidence (evidence 0.8 s old: perception CPU short (load 9.1 on 2 cores)")
    assert "frame p99 240 ms" in line and "35 % of frames dropped" in line
    assert "shed far, close_up, zoom_out, second_look (level 4 of 6)" in line


def test_an_idle_machine_is_not_called_short_of_cpu_and_keeping_up_says_nothing_of_perception() -> None:
    idle = snapshot(perception={"degrade": BEHIND, "load_1m": 1.2, "cores": 2})
    assert "CPU short" not in blocking_lines(idle)[0] and "behind the camera" in blocking_lines(idle)[0]
    keeps_up = {**BEHIND, "behind": False, "level": 0, "shed": []}
    assert perception_text({"degrade": keeps_up, "load_1m": 9.0, "cores": 2}) is None
    quiet = snapshot(perception={"degrade": keeps_up})
    assert blocking_lines(quiet) == ["stale_evidence (evidence 0.8 s old)"]


def test_older_person_distances_a_stalled_camera_and_no_evidence_are_told_apart() -> None:
    older = snapshot(evidence_age_s=0.05, persons_age_s=0.9, perception=None)
    assert blocking_lines(older) == ["stale_evidence (person distances 0.9 s old)"]
    stalled = snapshot(faults=["camera_stall"], perception=None)
    assert blocking_lines(stalled) == ["stale_evidence (evidence 0.8 s old: the camera delivers no frames)"]
    none_yet = snapshot(evidence_age_s=None, perception=None)
    assert blocking_lines(none_yet) == ["stale_evidence (no evidence yet)"]


def test_several_causes_keep_the_cores_order_and_get_their_own_reasons() -> None:
    lines = blocking_lines(snapshot(
        blocking=["drive_heartbeat_lost", "person_in_protective_zone", "stale_evidence"],
        fault_reasons={"drive_heartbeat_lost": "node 1: no heartbeat for 0.31 s"},
        persons=[{"distance_m": 2.4}, {"distance_m": 0.9}],
    ))  # fmt: skip
    assert lines[0] == "drive_heartbeat_lost (node 1: no heartbeat for 0.31 s)"
    assert lines[1] == "person_in_protective_zone (nearest person 0.9 m)"
    assert lines[2].startswith("stale_evidence (evidence 0.8 s old: perception")
