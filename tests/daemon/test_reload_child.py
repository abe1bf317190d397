"""A reload's validation runs in a bounded child process (issue 24, #1).

The real child (``python -m supervisor.daemon.reload_child``) for verdicts; a stand-in child
that never answers for the wall bound (a real parse can no longer take that long: the YAML work
bound stops it first, see tests/unit/test_config_hostile_files.py).
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from harness import wait_for

from supervisor.daemon.reload import ReloadManager, ReloadOutcome
from supervisor.daemon.reload_child import WALL_LIMIT_S, ValidatorChild
from supervisor.errors import ConfigError
from supervisor.vocabulary import State

REPO = Path(__file__).resolve().parents[2]
SLOW = "unknown_slow: [" + ", ".join(["[" * 60 + "]" * 60] * 2000) + "]\n"  # the file, 244 KB


@pytest.fixture
def child() -> Iterator[ValidatorChild]:
    validator = ValidatorChild()
    validator.start()
    yield validator
    validator.close()


def test_the_child_gives_the_config_or_the_located_errors(child: ValidatorChild, tmp_path: Path) -> None:
    cfg = child.validate(REPO / "config" / "default.yaml")
    assert cfg.control.rate_hz > 0
    bad = tmp_path / "bad.yaml"
    bad.write_text("control:\n  rate_hz: -3\n")
    with pytest.raises(ConfigError) as refused:
        child.validate(bad)
    assert refused.value.errors[0].startswith(f"{bad}:2: control.rate_hz:")
    slow = tmp_path / "slow.yaml"
    slow.write_text(SLOW)
    with pytest.raises(ConfigError, match="more YAML than a config has"):
        child.validate(slow)
    assert child.killed == 0


def test_the_child_is_the_kernel_s_first_choice_when_memory_runs_out(child: ValidatorChild) -> None:
    # the unit's MemoryMax=1G holds the daemon and its child: a child near its 768 MiB bound must
    # not make the kernel kill the daemon instead (the unit says OOMPolicy=continue with this)
    child.validate(REPO / "config" / "default.yaml")  # the child has started and bounded itself
    assert child._proc is not None
    assert Path(f"/proc/{child._proc.pid}/oom_score_adj").read_text().strip() == "1000"


def test_a_child_that_does_not_answer_is_killed_at_the_wall_bound_and_replaced(tmp_path: Path) -> None:
    script = "import sys, time; print('ready', flush=True); sys.stdin.readline(); time.sleep(60)"
    hang = [sys.executable, "-c", script]
    validator = ValidatorChild(command=hang)
    try:
        with pytest.raises(ConfigError, match=rf"did not finish within {WALL_LIMIT_S:g} s"):
            validator.validate(tmp_path / "any.yaml")
        assert validator.killed == 1 and validator._proc is None  # no process is left behind
    finally:
        validator.close()


def test_six_reloads_of_the_slow_file_leave_no_thread_behind(child: ValidatorChild, tmp_path: Path) -> None:
    # six reloads once left 7 validation threads running (5 -> 12) and RSS 48 -> 158 MB
    path = tmp_path / "config.yaml"
    path.write_text(SLOW)
    from supervisor.config.schema import SupervisorConfig

    manager = ReloadManager(path, SupervisorConfig(), lambda c: None, child.validate)
    verdicts = []
    for _ in range(6):
        manager.request("sighup")
        for _ in range(500):
            got = manager.poll(State.EXECUTING)
            if got:
                verdicts += got
                break
            threading.Event().wait(0.01)
    assert [v.outcome for v in verdicts] == [ReloadOutcome.REFUSED] * 6
    assert all("more YAML than a config has" in v.errors[0] for v in verdicts)
    wait_for(lambda: not [t for t in threading.enumerate() if t.name == "config-reload" and t.is_alive()],
             5, "every validation thread ended")


def test_the_child_never_imports_from_the_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # `python -m` puts the working directory first on sys.path: a root daemon started in a folder
    # others can write would have run their supervisor/__init__.py in the child
    planted = tmp_path / "supervisor"
    planted.mkdir()
    (planted / "__init__.py").write_text("raise SystemExit('imported from the working directory')\n")
    monkeypatch.chdir(tmp_path)
    validator = ValidatorChild()
    try:
        assert validator.validate(REPO / "config" / "default.yaml").control.rate_hz > 0
    finally:
        validator.close()
