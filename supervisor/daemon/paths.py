"""Where the daemon's socket and journal live when the config leaves them null.

This reads the process environment (systemd's ``RUNTIME_DIRECTORY`` / ``STATE_DIRECTORY``,
``XDG_*``) and the user id, so it sits in the runtime, not in the config models: the config
stays a pure description that the core may import.
"""

from __future__ import annotations

import os
from pathlib import Path

from supervisor.config.daemon import JournalConfig, SocketConfig
from supervisor.config.recorder import RecorderConfig

# systemd sets these for RuntimeDirectory= / StateDirectory= (see config/gesture-supervisor.service)
_RUNTIME_DIR_ENV = "RUNTIME_DIRECTORY"
_STATE_DIR_ENV = "STATE_DIRECTORY"
_DEFAULT_RUNTIME_DIR = Path("/run/gesture-supervisor")
_DEFAULT_STATE_DIR = Path("/var/lib/gesture-supervisor")


def _systemd_dir(env: str, fallback: Path) -> Path:
    # systemd may list several directories separated by ':'; ours is the first
    value = os.environ.get(env, "")
    return Path(value.split(":")[0]) if value else fallback


def _user_runtime_dir() -> Path:
    # a daemon started by hand as an ordinary user cannot create /run/gesture-supervisor
    base = os.environ.get("XDG_RUNTIME_DIR")
    return Path(base) / "gesture-supervisor" if base else Path(f"/tmp/gesture-supervisor-{os.getuid()}")


def _user_state_dir() -> Path:
    base = os.environ.get("XDG_STATE_HOME")
    return (Path(base) if base else Path.home() / ".local/state") / "gesture-supervisor"


def _is_root() -> bool:
    return os.geteuid() == 0


def socket_path(cfg: SocketConfig) -> Path:
    """The socket path the daemon binds, with the systemd runtime directory applied when null."""
    return socket_candidates(cfg)[0]


def socket_candidates(cfg: SocketConfig) -> list[Path]:
    """Where a client looks for the socket, in order (the daemon binds the first)."""
    if cfg.path is not None:
        return [Path(cfg.path)]
    paths = []
    if os.environ.get(_RUNTIME_DIR_ENV):
        paths.append(_systemd_dir(_RUNTIME_DIR_ENV, _DEFAULT_RUNTIME_DIR) / "control.sock")
    paths.append(_DEFAULT_RUNTIME_DIR / "control.sock")
    if not _is_root():
        user = _user_runtime_dir() / "control.sock"
        # a hand-started daemon binds the per-user path unless the system one is usable
        if not os.environ.get(_RUNTIME_DIR_ENV) and not os.access(_DEFAULT_RUNTIME_DIR, os.W_OK):
            paths.insert(0, user)
        else:
            paths.append(user)
    return paths


def journal_dir(cfg: JournalConfig) -> Path:
    """The journal directory, with the systemd state directory applied when ``dir`` is null."""
    if cfg.dir is not None:
        return Path(cfg.dir)
    if os.environ.get(_STATE_DIR_ENV) or _is_root():
        return _systemd_dir(_STATE_DIR_ENV, _DEFAULT_STATE_DIR) / "journal"
    return _user_state_dir() / "journal"


def incidents_dir(cfg: RecorderConfig) -> Path:
    """The incident recordings' directory, beside the journal when ``dir`` is null."""
    if cfg.dir is not None:
        return Path(cfg.dir)
    if os.environ.get(_STATE_DIR_ENV) or _is_root():
        return _systemd_dir(_STATE_DIR_ENV, _DEFAULT_STATE_DIR) / "incidents"
    return _user_state_dir() / "incidents"
