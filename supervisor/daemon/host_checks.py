"""What only the machine can tell about a config: checked by ``check-config`` and ``run`` alike.

A config can be valid as a file and still unusable here: ``daemon.socket.group`` naming a group
this machine does not have once passed ``check-config`` and then killed ``run`` with a
traceback. Whatever ``check-config`` accepts, ``run`` can start with, so both pass these checks
to :func:`~supervisor.files.config_file.load_config`, which reports them like any other error
(``file:line: path: message``).
"""

from __future__ import annotations

from supervisor.config.schema import SupervisorConfig
from supervisor.daemon.control_socket import resolve_group
from supervisor.errors import ControlSocketError

Problem = tuple[tuple[str | int, ...], str]


def host_problems(cfg: SupervisorConfig) -> list[Problem]:
    """(YAML path, message) for each setting this machine cannot honour."""
    problems: list[Problem] = []
    group = cfg.daemon.socket.group
    if group is not None:
        try:
            resolve_group(group)
        except ControlSocketError:
            problems.append((("daemon", "socket", "group"), f"no such group '{group}' on this machine"))
    return problems
