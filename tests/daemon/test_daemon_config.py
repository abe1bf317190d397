"""The ``daemon:`` section: safe defaults, refused unsafe values, systemd directories."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from supervisor.config.daemon import DaemonConfig, JournalConfig, MetricsConfig, SocketConfig
from supervisor.daemon.paths import journal_dir, socket_path


def test_defaults_are_loopback_metrics_and_owner_group_socket() -> None:
    cfg = DaemonConfig()

    assert cfg.metrics.address == "127.0.0.1" and cfg.socket.mode == 0o660
    assert cfg.journal.stop_on_journal_failure is False


@pytest.mark.parametrize("address", ["0.0.0.0", "192.168.1.10", "::"])
def test_non_loopback_metrics_are_refused_unless_allowed(address: str) -> None:
    with pytest.raises(ValidationError, match="allow_non_loopback"):
        MetricsConfig(address=address)
    assert MetricsConfig(address=address, allow_non_loopback=True).address == address


def test_metrics_address_must_be_an_ip() -> None:
    with pytest.raises(ValidationError, match="not an IP address"):
        MetricsConfig(address="localhost")


@pytest.mark.parametrize("mode", [0o666, 0o664, 0o400])
def test_socket_modes_that_open_it_to_others_or_lock_out_the_owner_are_refused(mode: int) -> None:
    with pytest.raises(ValidationError):
        SocketConfig(mode=mode)


def test_yaml_decimal_mode_gets_a_hint() -> None:
    with pytest.raises(ValidationError, match='write "0660"'):
        SocketConfig(mode=660)
    assert SocketConfig.model_validate({"mode": "0640"}).mode == 0o640


def test_systemd_directories_are_used_when_paths_are_null(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RUNTIME_DIRECTORY", "/run/gs")
    monkeypatch.setenv("STATE_DIRECTORY", "/var/lib/gs:/var/lib/other")

    assert socket_path(SocketConfig()) == Path("/run/gs/control.sock")
    assert journal_dir(JournalConfig()) == Path("/var/lib/gs/journal")
    assert socket_path(SocketConfig(path="/x.sock")) == Path("/x.sock")
