"""Where a drive's object dictionary (EDS, CiA 306) is: the config names it, this makes it a file."""

from __future__ import annotations

from pathlib import Path

from supervisor.config.drives import DriveSetup

#: the project's own drive description (the simulator's default dictionary)
PROJECT_EDS = Path(__file__).resolve().parents[2] / "config" / "cia402_drive.eds"


def eds_path(setup: DriveSetup) -> Path:
    """The EDS file of one drive: ``can.*_drive.eds``, or the project's when that is null."""
    return Path(setup.eds) if setup.eds is not None else PROJECT_EDS
