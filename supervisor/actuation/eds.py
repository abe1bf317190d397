"""A drive's object dictionary (EDS, CiA 306): where the file is, and reading it without trusting it.

The config names the file (:func:`eds_path`). canopen's EDS importer reads whatever it is given
(a FIFO blocks it, ``/dev/zero`` fills the memory) and either raises whatever ``configparser``
raises or silently takes the last of two duplicate options. Here, before it sees the text:

* the path must be a regular file (checked on the opened descriptor, opened non-blocking so a
  FIFO cannot hold the caller) of at most :data:`MAX_EDS_BYTES`;
* every line is a ``[section]``, a ``NAME=VALUE`` option, a comment or blank; options come after
  a section header; no section and no option in a section appears twice;
* every object or sub-object section of a variable (ObjectType 0x7, the default) has a
  ``DataType``.

Each problem is a :class:`~supervisor.errors.DriveConfigError` ``EDS FILE:LINE: what``;
:class:`EdsLines` gives the line of an object's section or of an option for later messages (a
type too narrow for what the master writes, an identity the config does not name).

The EDS is read here, in the actuation edge that hands it to canopen, not in
:mod:`supervisor.files` (the edge for the project's YAML and journal files): the two edges are
independent layers (``pyproject.toml``), and :mod:`supervisor.files.bounded_read` judges the path
by ``stat`` before ``open``, which a FIFO swapped in between still blocks; here the judgement is on
the descriptor opened with ``O_NONBLOCK``.
"""

from __future__ import annotations

import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path

from supervisor.config.drives import DriveSetup
from supervisor.errors import DriveConfigError

#: the project's own drive description (the simulator's default dictionary)
PROJECT_EDS = Path(__file__).resolve().parents[2] / "config" / "cia402_drive.eds"

MAX_EDS_BYTES = 4 * 1024 * 1024  # the largest real EDS files are a few hundred kB


def eds_path(setup: DriveSetup) -> Path:
    """The EDS file of one drive: ``can.*_drive.eds``, or the project's when that is null."""
    return Path(setup.eds) if setup.eds is not None else PROJECT_EDS


_SECTION = re.compile(r"^\[([^\]]+)\]\s*$")
_OBJECT = re.compile(r"^([0-9A-Fa-f]{4})(?:sub([0-9A-Fa-f]{1,2}))?$")


def read_text(path: Path, node_id: int) -> str:
    """The file's text, read within the bounds above.

    Raises:
        DriveConfigError: not a regular file, too large, unreadable (naming the file).
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except ValueError:
        raise DriveConfigError(node_id, f"EDS {path!r}: the path contains a NUL byte") from None
    except OSError as exc:
        raise DriveConfigError(node_id, f"EDS {path}: cannot open: {exc.strerror or exc}") from exc
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise DriveConfigError(
                node_id, f"EDS {path}: not a regular file (a FIFO, a device or a directory)"
            )
        if info.st_size > MAX_EDS_BYTES:
            raise DriveConfigError(
                node_id, f"EDS {path}: {info.st_size} bytes, more than an EDS may have ({MAX_EDS_BYTES})"
            )
        with os.fdopen(fd, "rb", closefd=False) as fp:
            data = fp.read(MAX_EDS_BYTES + 1)
    except OSError as exc:
        raise DriveConfigError(node_id, f"EDS {path}: cannot read: {exc.strerror or exc}") from exc
    finally:
        os.close(fd)
    if len(data) > MAX_EDS_BYTES:
        raise DriveConfigError(node_id, f"EDS {path}: more than {MAX_EDS_BYTES} bytes")
    return data.decode("latin-1")  # EDS files are ASCII; latin-1 decodes any byte


@dataclass(frozen=True, slots=True)
class EdsLines:
    """Where things are in one EDS file: the line of each section and of each option (upper-case
    names), for ``FILE:LINE`` in messages."""

    path: Path
    sections: dict[str, int] = field(default_factory=dict)
    options: dict[tuple[str, str], int] = field(default_factory=dict)

    def where(self, line: int | None) -> str:
        return f"{self.path}:{line}" if line is not None else str(self.path)

    def section_line(self, index: int, subindex: int, is_record: bool) -> int | None:
        """The line of an object's section: ``[6060]`` or, in a record/array, ``[1016sub1]``."""
        if is_record:
            return self.sections.get(f"{index:04X}SUB{subindex:X}")
        return self.sections.get(f"{index:04X}")

    def option_line(self, section: str, option: str) -> int | None:
        return self.options.get((section.upper(), option.upper()))


def check_text(text: str, path: Path, node_id: int) -> EdsLines:
    """Where each section and option is; raises on the first malformed line.

    Raises:
        DriveConfigError: ``EDS FILE:LINE: what``.
    """
    lines = EdsLines(path)
    sections = lines.sections
    options: dict[str, int] = {}
    section: str | None = None
    types: dict[str, tuple[int, str | None, str | None]] = {}  # section -> (line, ObjectType, DataType)
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith((";", "#")):
            continue
        header = _SECTION.match(line)
        if header is not None:
            section = header.group(1).strip().upper()
            if section in sections:
                raise DriveConfigError(
                    node_id,
                    f"EDS {path}:{number}: duplicate section [{section}] (first at line {sections[section]})",
                )
            sections[section] = number
            options = {}
            if _OBJECT.match(section):
                types[section] = (number, None, None)
            continue
        if section is None:
            raise DriveConfigError(node_id, f"EDS {path}:{number}: an option before any [section] header")
        name, sep, value = line.partition("=")
        if not sep or not name.strip():
            raise DriveConfigError(
                node_id, f"EDS {path}:{number}: not a NAME=VALUE line in [{section}]: {line[:60]!r}"
            )
        key = name.strip().upper()
        if key in options:
            raise DriveConfigError(
                node_id,
                f"EDS {path}:{number}: duplicate option {name.strip()} in [{section}] "
                f"(first at line {options[key]})",
            )
        options[key] = number
        lines.options[(section, key)] = number
        if section in types and key in ("OBJECTTYPE", "DATATYPE"):
            first, object_type, data_type = types[section]
            value = value.split(";")[0].strip()
            types[section] = (first, value, data_type) if key == "OBJECTTYPE" else (first, object_type, value)
    if not sections:
        raise DriveConfigError(node_id, f"EDS {path}: no [section] header: not an EDS")
    for name, (number, object_type, data_type) in types.items():
        is_var = object_type is None or _int(object_type) == 0x7
        if is_var and data_type is None:
            raise DriveConfigError(node_id, f"EDS {path}:{number}: [{name}] has no DataType")
    return lines


def _int(text: str) -> int | None:
    try:
        return int(text, 0)
    except ValueError:
        return None

