"""Scenario and evidence-log sources: replay on the loop clock, clear errors for bad files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from supervisor.errors import SourceError
from supervisor.files.scenario import load_scenario
from supervisor.runtime.sources import (
    EvidenceLogRecorder,
    EvidenceLogSource,
    ScenarioSource,
    open_source,
    read_evidence_log,
)
from supervisor.vocabulary import Direction, Fault, Gesture

from .harness import StaticSource, build_harness

DEMO = Path(__file__).resolve().parents[2] / "config" / "scenarios" / "demo.yaml"


def _write(path: Path, lines: list[object]) -> Path:
    path.write_text("\n".join(json.dumps(x) if not isinstance(x, str) else x for x in lines) + "\n")
    return path


def test_evidence_log_replays_on_the_loop_clock(tmp_path: Path) -> None:
    log = _write(tmp_path / "e.jsonl", [
        "# recorded by hand",
        {"t": 0.0, "reset": True},
        {"t": 0.5, "hand": {"gesture": "pointing", "confidence": 0.9, "direction": "E"}},
        {"t": 1.0, "hand": None, "persons": [{"distance_m": 2.0}], "faults": ["camera_stall"]},
    ])  # fmt: skip
    src = EvidenceLogSource(log)
    first = src.poll(100.0)
    assert first.evidence_t == 100.0 and first.reset_requested and first.hand is None
    assert not src.poll(100.02).reset_requested  # one pulse only
    mid = src.poll(100.6)
    assert mid.evidence_t == pytest.approx(100.5)
    assert mid.hand is not None and mid.hand.gesture is Gesture.POINTING and mid.hand.direction is Direction.E
    end = src.poll(101.0)
    assert end.hand is None and end.persons[0].distance_m == 2.0 and end.faults == {Fault.CAMERA_STALL}
    assert end.finished and not mid.finished


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("{not json", "e.jsonl:2:"),
        (json.dumps({"t": 0.5, "hand": {"gesture": "wave"}}), "e.jsonl:2: hand.gesture"),
        (json.dumps({"t": 0.5, "faults": ["gremlins"]}), "e.jsonl:2: faults"),
        (json.dumps({"t": 0.5, "colour": "red"}), "e.jsonl:2: unknown keys ['colour']"),
        (json.dumps({"hand": None}), "e.jsonl:2: missing t"),
        (json.dumps({"t": -0.5}), "e.jsonl:2: t: -0.5"),
        (json.dumps({"t": 0.5, "persons": [{"distance_m": -1}]}), "e.jsonl:2: persons[].distance_m"),
    ],
)
def test_bad_evidence_log_line_names_file_and_line(tmp_path: Path, line: str, message: str) -> None:
    path = tmp_path / "e.jsonl"
    path.write_text(json.dumps({"t": 0.0}) + "\n" + line + "\n")
    with pytest.raises(SourceError, match=None) as err:
        read_evidence_log(path)
    assert message in str(err.value)


def test_evidence_log_errors_for_time_going_back_missing_and_empty_files(tmp_path: Path) -> None:
    back = _write(tmp_path / "back.jsonl", [{"t": 1.0}, {"t": 0.5}])
    with pytest.raises(SourceError, match=r"back\.jsonl:2: t 0\.5 goes back in time"):
        read_evidence_log(back)
    with pytest.raises(SourceError, match="cannot read"):
        read_evidence_log(tmp_path / "missing.jsonl")
    with pytest.raises(SourceError, match="no frames"):
        read_evidence_log(_write(tmp_path / "empty.jsonl", ["# nothing"]))


def test_open_source_specs(tmp_path: Path) -> None:
    assert isinstance(open_source(f"scenario:{DEMO}"), ScenarioSource)
    with pytest.raises(SourceError, match="expected scenario:PATH"):
        open_source("scenario")
    with pytest.raises(SourceError, match="unknown kind"):
        open_source("tape:x")
    bad = tmp_path / "bad.yaml"
    bad.write_text("duration: 1\nsteps:\n  - t: 2.0\n")
    with pytest.raises(SourceError, match=r"bad\.yaml:3"):
        open_source(f"scenario:{bad}")


def test_scenario_source_gives_the_scenario_inputs_shifted_to_the_loop_clock() -> None:
    scenario = load_scenario(DEMO)
    src = ScenarioSource(scenario)
    start = 50.0
    resets, expected_edges, previous = [], [], False
    for k in range(0, int(scenario.duration * 50)):
        t = k / 50
        sample = src.poll(start + t)
        expected = scenario.inputs_at(t)
        assert sample.hand == expected.hand and sample.faults == expected.faults
        assert expected.evidence_t is not None
        assert sample.evidence_t == pytest.approx(start + expected.evidence_t)
        if sample.reset_requested:
            resets.append(k)
        if expected.reset_requested and not previous:
            expected_edges.append(k)
        previous = expected.reset_requested
    assert resets == expected_edges and len(resets) == len(scenario.resets)  # one pulse per reset


def test_scenario_reset_is_not_missed_by_a_late_tick(tmp_path: Path) -> None:
    path = tmp_path / "resets.yaml"
    path.write_text("rate_hz: 30\nduration: 8\nsteps:\n- {t: 0.0, reset: true}\n- {t: 5.0, reset: true}\n")
    scenario = load_scenario(path)
    src = ScenarioSource(scenario)
    src.poll(0.0)
    late = [src.poll(t).reset_requested for t in (4.0, 5.3, 5.4)]  # the frame at 5.0 never polled
    assert late == [False, True, False]


def test_recorded_evidence_replays_the_same_evidence(tmp_path: Path) -> None:
    source = StaticSource()
    h = build_harness(source)
    path = tmp_path / "rec.jsonl"
    recorder = EvidenceLogRecorder(path)
    h.loop.observers.append(recorder)
    try:
        h.run_ticks(10)
        source.hand = load_scenario(DEMO).segment_at(1.0).hand  # pointing N
        h.run_ticks(10)
        source.reset_next = True
        h.run_ticks(5)
    finally:
        recorder.close()
        h.close()
    recorded = read_evidence_log(path)
    live = [r.sample for r in h.records if r.sample.evidence_t is not None]
    assert len(recorded) == len(live)
    assert [f.sample.hand for f in recorded] == [s.hand for s in live]
    assert [f.sample.reset_requested for f in recorded] == [s.reset_requested for s in live]
