"""Reload decisions: validate off the tick, refuse bad files (old kept), apply only at safe points."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from supervisor.config.schema import SupervisorConfig
from supervisor.daemon.reload import (
    VALIDATION_TIMEOUT_S,
    ReloadManager,
    ReloadOutcome,
    ReloadReport,
    changed_paths,
)
from supervisor.vocabulary import State


class _Loader:
    """Returns prepared configs per call (the real loader is exercised by the daemon tests)."""

    def __init__(self, *results: SupervisorConfig | Exception) -> None:
        self.results = list(results)

    def __call__(self, path: Path) -> SupervisorConfig:
        result = self.results.pop(0)
        if isinstance(result, Exception):
            raise result
        return result


class _BadFileError(Exception):
    def __init__(self) -> None:
        super().__init__("bad")
        self.errors = ["cfg.yaml:3: proximity.warning_distance_m: must be greater than protective"]


def _poll_until(manager: ReloadManager, state: State) -> list[ReloadReport]:
    for _ in range(200):
        reports = manager.poll(state)
        if reports:
            return reports
        time.sleep(0.01)
    raise AssertionError("no verdict")


OLD = SupervisorConfig()
NEW = SupervisorConfig.model_validate({"proximity": {"protective_distance_m": 1.5}})


def test_a_bad_file_is_refused_with_its_errors_and_the_old_config_stays() -> None:
    applied: list[SupervisorConfig] = []
    manager = ReloadManager(Path("cfg.yaml"), OLD, applied.append, _Loader(_BadFileError()))

    manager.request("sighup")
    (report,) = _poll_until(manager, State.IDLE)

    assert report.outcome is ReloadOutcome.REFUSED
    assert report.errors == ("cfg.yaml:3: proximity.warning_distance_m: must be greater than protective",)
    assert manager.current is OLD and applied == []


def test_a_good_file_waits_while_executing_and_is_applied_when_idle() -> None:
    applied: list[SupervisorConfig] = []
    manager = ReloadManager(Path("cfg.yaml"), OLD, applied.append, _Loader(NEW))

    manager.request("socket")
    (pending,) = _poll_until(manager, State.EXECUTING)
    still_pending = manager.poll(State.HOME)  # homing is not a safe point either
    (applied_report,) = manager.poll(State.IDLE)

    assert pending.outcome is ReloadOutcome.PENDING and still_pending == [] and applied == [NEW]
    assert applied_report.outcome is ReloadOutcome.APPLIED
    assert applied_report.changed == ("proximity.protective_distance_m",)
    assert manager.current == NEW


def test_a_good_file_at_a_safe_point_is_applied_at_once() -> None:
    applied: list[SupervisorConfig] = []
    manager = ReloadManager(Path("cfg.yaml"), OLD, applied.append, _Loader(NEW))

    gen = manager.request("sighup")
    (report,) = _poll_until(manager, State.ESTOP)

    assert report.outcome is ReloadOutcome.APPLIED and applied == [NEW]
    assert manager.wait_verdict(gen, 0.1) == report


def test_changes_that_need_a_restart_are_refused() -> None:
    manager = ReloadManager(
        Path("c.yaml"),
        OLD,
        lambda c: None,
        _Loader(
            OLD.model_copy(
                update={
                    "daemon": OLD.daemon.model_copy(
                        update={"metrics": OLD.daemon.metrics.model_copy(update={"port": 1234})}
                    ),
                }
            )
        ),
    )

    manager.request("sighup")
    (report,) = _poll_until(manager, State.IDLE)

    assert report.outcome is ReloadOutcome.REFUSED
    assert report.errors == ("daemon.metrics.port: changing this needs a restart",)


def test_distance_model_changes_need_a_restart_but_zone_changes_apply_live() -> None:
    # the running perception pipeline measured distances with the old camera model; reporting
    # the new focal length as applied would claim distances it does not compute
    camera = OLD.proximity.camera.model_copy(update={"horizontal_fov_deg": None, "focal_length_px": 900.0})
    refocused = OLD.model_copy(update={"proximity": OLD.proximity.model_copy(update={"camera": camera})})
    refused = ReloadManager(Path("c.yaml"), OLD, lambda c: None, _Loader(refocused))
    refused.request("sighup")
    (report,) = _poll_until(refused, State.IDLE)
    assert report.outcome is ReloadOutcome.REFUSED
    assert all(e.startswith("proximity.camera.") for e in report.errors) and report.errors
    assert refused.current is OLD

    applied: list[SupervisorConfig] = []
    live = ReloadManager(Path("c.yaml"), OLD, applied.append, _Loader(NEW))  # protective distance
    live.request("sighup")
    (report,) = _poll_until(live, State.IDLE)
    assert report.outcome is ReloadOutcome.APPLIED and applied == [NEW]


def test_an_identical_file_is_reported_unchanged_and_built_in_defaults_cannot_reload() -> None:
    same = ReloadManager(Path("c.yaml"), OLD, lambda c: None, _Loader(SupervisorConfig()))
    none = ReloadManager(None, OLD, lambda c: None, _Loader())

    same.request("sighup")
    none.request("sighup")

    assert _poll_until(same, State.IDLE)[0].outcome is ReloadOutcome.UNCHANGED
    assert _poll_until(none, State.IDLE)[0].outcome is ReloadOutcome.REFUSED


def test_changed_paths_lists_leaves() -> None:
    assert changed_paths(OLD, NEW) == ("proximity.protective_distance_m",)
    assert changed_paths(OLD, OLD) == ()


def test_command_line_overrides_are_not_a_change_and_stay_in_force() -> None:
    file_cfg = SupervisorConfig()
    running = file_cfg.model_copy(update={"can": file_cfg.can.model_copy(update={"channel": "vcan7"})})
    applied: list[SupervisorConfig] = []
    manager = ReloadManager(Path("c.yaml"), running, applied.append, _Loader(NEW), baseline=file_cfg)

    manager.request("sighup")
    (report,) = _poll_until(manager, State.IDLE)

    assert report.outcome is ReloadOutcome.APPLIED and report.changed == ("proximity.protective_distance_m",)
    assert applied[0].can.channel == "vcan7" and applied[0].proximity.protective_distance_m == 1.5


# --- bounded validation (issue 10, items 3 and 6) ---------------------------------------------
def test_a_validation_thread_that_cannot_start_is_a_refusal_and_the_next_reload_runs(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    manager = ReloadManager(Path("c.yaml"), OLD, lambda c: None, _Loader(NEW))
    real_start = threading.Thread.start

    def no_more_tasks(thread: threading.Thread) -> None:
        raise RuntimeError("can't start new thread")  # what TasksMax= does

    monkeypatch.setattr(threading.Thread, "start", no_more_tasks)
    manager.request("sighup")
    refused = manager.poll(State.IDLE)  # must not raise into the tick
    monkeypatch.setattr(threading.Thread, "start", real_start)
    manager.request("sighup")
    (applied,) = _poll_until(manager, State.IDLE)

    assert [r.outcome for r in refused] == [ReloadOutcome.REFUSED]
    assert "cannot start the validation thread" in refused[0].errors[0]
    assert applied.outcome is ReloadOutcome.APPLIED


def test_a_validation_that_never_finishes_is_refused_at_its_deadline_and_the_next_one_runs() -> None:
    release = threading.Event()
    now = [0.0]

    def stuck_then_good(path: Path) -> SupervisorConfig:
        if not release.is_set():
            release.wait(5.0)  # a FIFO read or a parse that does not end
            return OLD
        return NEW

    manager = ReloadManager(Path("c.yaml"), OLD, lambda c: None, stuck_then_good, clock=lambda: now[0])
    manager.request("sighup")
    assert manager.poll(State.IDLE) == []
    now[0] = VALIDATION_TIMEOUT_S + 0.1
    timed_out = manager.poll(State.IDLE)
    release.set()
    manager.request("socket:root")
    (next_one,) = _poll_until(manager, State.IDLE)

    assert [r.outcome for r in timed_out] == [ReloadOutcome.REFUSED]
    assert "did not finish within" in timed_out[0].errors[0]
    assert next_one.outcome is ReloadOutcome.APPLIED
