"""``bench`` as a real subprocess on the built-in clip, and ``check-config --bench`` on its JSON."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from perception.helpers import REPO, assert_clean_failure, run_cli

ROW_FIELDS = {"frames_per_s", "capture_to_evidence", "capture_to_person", "non_inference",
              "capture_to_can", "cpu_percent", "cpu_per_core", "rss_mib"}


@pytest.mark.models
def test_bench_json_on_the_builtin_clip_then_check_config_against_it(
    model_env: dict[str, str], tmp_path: Path
) -> None:
    proc = run_cli(["bench", "--seconds", "2", "--only", "hand,pipeline,loop", "--json"], env=model_env,
                   timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert "builtin clip" in report["source"] and report["machine"]["cores"] >= 1
    rows = {r["name"]: r for r in report["rows"]}
    assert list(rows) == ["hand", "pipeline", "loop"]
    for row in rows.values():
        assert set(row) >= ROW_FIELDS and row["frames"] > 0 and row["frames_per_s"] > 0
        assert row["capture_to_evidence"]["p50_ms"] <= row["capture_to_evidence"]["p99_ms"]
    assert rows["loop"]["capture_to_can"]["p50_ms"] > 0  # frames reached the virtual bus
    assert rows["hand"]["capture_to_can"] is None
    assert "pipeline_throughput_vs_hand" in report["ratios"]
    assert "side by side" in proc.stderr and "full loop" in proc.stderr  # the progress bar

    bench = tmp_path / "bench.json"
    bench.write_text(proc.stdout)
    loose = tmp_path / "loose.yaml"
    loose.write_text("proximity:\n  separation:\n    pipeline_latency_s: 2.0\n")
    ok = run_cli(["check-config", str(loose), "--bench", str(bench)])
    assert ok.returncode == 0 and "latency budget covers" in ok.stdout, ok.stderr


@pytest.mark.models
def test_bench_paced_delivers_at_camera_pace_and_reports_the_paced_object(model_env: dict[str, str]) -> None:
    proc = run_cli(["bench", "--paced", "15", "--seconds", "4", "--json"], env=model_env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert [r["name"] for r in report["rows"]] == ["paced", "paced_all_pose"]
    assert "paced at 15 frames/s" in report["source"]
    for name in ("paced", "paced_all_pose"):
        paced = report[name]
        # the camera's pace, not the decoder's: about 15 frames/s (a late decode slips, never more)
        assert 10.0 <= paced["fps_in"] <= 15.5, paced
        assert paced["hands_frames"] + paced["dropped"] <= paced["frames_in"]
        assert 0 < paced["pose_frames"] <= paced["frames_in"]
        # both measured; not ordered: CAN latency is taken on the evidence samples a tick acted
        # on (a newer sample before the tick supersedes one), a subset of the frames whose
        # evidence latency is taken, so its p99 can fall below theirs (a CI run under load: 65.6
        # against 73.1 ms)
        assert paced["capture_to_can_p99_ms"] > 0 and paced["capture_to_evidence_p99_ms"] > 0
        assert len(paced["cpu_per_core_percent"]) == report["machine"]["cores"]
    assert report["paced"]["degrade"]["max_level"] >= 1  # the built-in clip has no hand: looks to shed
    assert report["paced_all_pose"]["degrade"]["changes"] == 0  # the comparison sheds nothing
    refused = run_cli(["bench", "--paced", "15", "--only", "hand"], env=model_env)
    assert refused.returncode == 2 and "configurations: paced, paced_all_pose" in refused.stderr


def _report(tmp_path: Path, evidence_p99_ms: float, person_p99_ms: float, can_p99_ms: float) -> Path:
    def pair(p99: float) -> dict[str, float]:
        return {"p50_ms": p99 / 2, "p99_ms": p99}

    row = {"name": "loop", "capture_to_evidence": pair(evidence_p99_ms),
           "capture_to_person": pair(person_p99_ms), "capture_to_can": pair(can_p99_ms)}
    path = tmp_path / "bench.json"
    path.write_text(json.dumps({"rows": [row]}))
    return path


def test_check_config_refuses_a_budget_tighter_than_measured(tmp_path: Path) -> None:
    # default budget: pipeline_latency_s 0.2 s, control period 0.02 s; the latency term is what
    # the robot measured, not a guess: a smaller one makes every protective distance too short
    bench = _report(tmp_path, evidence_p99_ms=120.0, person_p99_ms=480.0, can_p99_ms=520.0)
    proc = run_cli(["check-config", str(REPO / "config/default.yaml"), "--bench", str(bench)])
    assert proc.returncode == 2, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if "proximity.separation.pipeline_latency_s" in line]
    assert len(errors) == 2, proc.stderr
    assert "0.2 s is tighter than the measured capture→person p99 0.480 s plus the 0.05 s margin" in errors[0]
    # Sp(0) = 1.6 x (0.48 + 0.05 + 0.025) + 1.12 = 2.01 m instead of 1.48 m
    assert "the protective distance would be 2.01 m, not 1.48 m" in errors[0]
    assert "set it to at least 0.530" in errors[0]
    assert "capture→CAN p99 0.520 s" in errors[1]


def test_check_config_show_works_the_envelope_with_the_measured_latency(tmp_path: Path) -> None:
    bench = _report(tmp_path, evidence_p99_ms=100.0, person_p99_ms=300.0, can_p99_ms=330.0)
    loose = tmp_path / "loose.yaml"
    loose.write_text("proximity:\n  separation:\n    pipeline_latency_s: 0.35\n")
    proc = run_cli(["check-config", str(loose), "--bench", str(bench), "--show"])
    assert proc.returncode == 0, proc.stderr
    assert "measured p99 plus margin 0.350 s, configured 0.35 s" in proc.stdout


def test_check_config_is_quiet_when_the_budget_covers_the_measurement(tmp_path: Path) -> None:
    bench = _report(tmp_path, evidence_p99_ms=50.0, person_p99_ms=114.0, can_p99_ms=72.0)  # the paced run
    proc = run_cli(["check-config", str(REPO / "config/default.yaml"), "--bench", str(bench)])
    assert proc.returncode == 0 and "warning" not in proc.stderr, proc.stderr
    assert "latency budget covers" in proc.stdout


def test_check_config_refuses_a_file_that_is_not_a_bench_report(tmp_path: Path) -> None:
    junk = tmp_path / "junk.json"
    junk.write_text("{not json")
    assert_clean_failure(run_cli(["check-config", str(REPO / "config/default.yaml"), "--bench", str(junk)]),
                         2, "junk.json", "bench report")
    empty = tmp_path / "empty.json"
    empty.write_text('{"rows": []}')
    assert_clean_failure(run_cli(["check-config", str(REPO / "config/default.yaml"), "--bench", str(empty)]),
                         2, "no 'paced', 'loop' or 'pipeline' row")


def test_bench_ends_with_a_verdict_on_the_configured_budget() -> None:
    from supervisor.cli.bench import verdict
    from supervisor.config.schema import SupervisorConfig

    def row(person_p99_ms: float) -> dict[str, object]:
        pair = {"p50_ms": 10.0, "p99_ms": person_p99_ms}
        return {"name": "loop", "capture_to_evidence": {"p50_ms": 5.0, "p99_ms": 50.0},
                "capture_to_person": pair, "capture_to_can": {"p50_ms": 20.0, "p99_ms": 100.0}}

    cfg = SupervisorConfig()
    assert verdict(cfg, [row(140.0)], None).startswith("verdict: this computer keeps the latency budget")
    slow = verdict(cfg, [row(900.0)], None)
    assert slow.startswith("verdict: TOO SLOW") and "capture→person p99 0.900 s" in slow
    assert verdict(cfg, [{"name": "hand"}], None).startswith("verdict: none")
