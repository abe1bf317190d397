"""Boot-up configuration of the CiA 402 drives by SDO, from each drive's EDS (set-up path).

Runs in each drive's boot process (:mod:`supervisor.actuation.drive_boot`: a thread of its
own, at start and again after every reboot of the drive), on the boot bus with canopen's SDO
client; it never touches a tick. Per drive, in this order, every write read back:

1. NMT enter pre-operational (PDO configuration is changed only there);
2. identity: 0x1000 must be a CiA 402 device, 0x1018:01/02 the configured vendor id and product
   code;
3. modes of operation 0x6060 = profile velocity;
4. the PDOs the loop uses (:data:`~supervisor.actuation.canopen_frames.PDO_LAYOUTS`): for each,
   disable (COB-ID bit 31), transmission type, mapping count 0, the entries, the count, event
   timer, enable;
5. producer heartbeat 0x1017;
6. the quick stop deceleration (``can.limits.quick_stop_deceleration_mps2``) into the object
   the drive really quick-stops with (:func:`quick_stop_object`): 0x6085 where the drive has
   it; on a drive without 0x6085 (the ADI AGV firmware quick-stops on its profile
   deceleration) 0x6084 gets the harder of the quick stop and the controlled stop deceleration,
   so a quick stop needs no SDO write at the moment it is commanded (the controlled stop's
   ramp is the supervisor's acceleration limiter, which the drive follows); a drive with
   neither is refused;
7. where the drive has them: consumer heartbeat 0x1016 on the supervisor's NMT heartbeat,
   abort connection option 0x6007 = quick stop, quick stop option 0x605A, profile acceleration
   / deceleration 0x6083 / 0x6084, max profile velocity 0x607F; and the RPDO event timer
   0x1400:05 when the config asks for it;
8. one command path: every other RPDO and TPDO the dictionary has (0x1400ff, 0x1800ff) is
   disabled (COB-ID bit 31, the rest of the COB-ID kept) and read back;
9. NMT start.

A write the config needs on an object the EDS lacks, an SDO abort, a timeout, a read-back that
differs, any odd answer (a short frame, a wrong toggle bit, more or fewer bytes than the
object's type; an endless segmented upload is cut off at :data:`MAX_UPLOAD_BYTES`), or a drive
with no dead-man of its own and no declared external stop chain refuses the drive:
:class:`DriveConfigError`, one line naming the node, the object (hex; COB-IDs and mapping entries
in hex too) and the CiA 301 abort text. No answer at all is :class:`DriveSilentError` (the boot
process keeps the drive waiting for its boot-up). canopen's own ``PdoMap.save()`` is not used
for step 4 because it reads nothing back and its abort does not say which object failed.
"""

from __future__ import annotations

import logging
import math
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING

from supervisor.actuation import canopen_frames as co
from supervisor.actuation.eds import EdsLines, check_text, eds_path, read_text
from supervisor.actuation.kinematics import BaseGeometry
from supervisor.config.can import CanConfig
from supervisor.config.drives import DriveSetup
from supervisor.errors import DriveConfigError, DriveSilentError

if TYPE_CHECKING:
    import canopen
    from canopen.objectdictionary import ObjectDictionary, ODVariable

logger = logging.getLogger(__name__)

CIA402_PROFILE = 402
PDO_INVALID = 0x8000_0000
TPDO_NO_RTR = 0x4000_0000
ABORT_CONNECTION_QUICK_STOP = 3  # 0x6007: quick stop on a heartbeat / connection loss
QUICK_STOP_STAY = 6  # 0x605A: quick stop ramp (0x6085), then stay in quick stop active
TRANSMISSION_EVENT_DRIVEN = 0xFF
MAX_VELOCITY_MARGIN = 1.1  # 0x607F sits this much above the fastest wheel speed the core commands

#: the PDO parameter records per loop PDO: (communication, mapping)
_PDO_RECORDS: dict[co.Pdo, tuple[int, int]] = {
    co.Pdo.RPDO1: (0x1400, 0x1600),
    co.Pdo.TPDO1: (0x1800, 0x1A00),
    co.Pdo.TPDO2: (0x1801, 0x1A01),
}
_BITS = {"H": 16, "b": 8, "i": 32}


class DeadManKind(StrEnum):
    CONSUMER_HEARTBEAT = "consumer heartbeat"
    RPDO_DEADLINE = "RPDO deadline"
    NONE = "none"


@dataclass(frozen=True, slots=True)
class DeadMan:
    """What stops a drive by itself when the supervisor dies."""

    kind: DeadManKind
    ms: int = 0

    def describe(self) -> str:
        return "none" if self.kind == DeadManKind.NONE else f"{self.kind.value} of {self.ms} ms"


@dataclass(frozen=True, slots=True)
class Write:
    """One object the boot configuration writes (and reads back)."""

    index: int
    subindex: int
    value: int
    what: str
    required: bool = True  # False: written only where the EDS has the object
    packed: bool = False  # a COB-ID or a packed entry (mapping, consumer heartbeat): shown in hex

    def where(self) -> str:
        return f"0x{self.index:04X}:{self.subindex:02X}"

    def show(self, value: int) -> str:
        return f"0x{value:08X}" if self.packed else str(value)


@dataclass(frozen=True, slots=True)
class DriveConfigured:
    """A drive configured at boot: what was written (read back) and how long it took."""

    side: str
    node_id: int
    dead_man: DeadMan
    external_stop_chain: bool
    values: dict[str, int] = field(default_factory=dict)
    boot_s: float = 0.0

    def describe(self) -> str:
        chain = ", external stop chain declared" if self.external_stop_chain else ""
        return f"{self.side} drive (node {self.node_id}): dead-man {self.dead_man.describe()}{chain}"


@dataclass(frozen=True, slots=True)
class BootPhaseView:
    """Where one drive's boot process stands (:mod:`supervisor.actuation.drive_boot`).

    ``phase``: ``waiting for boot-up``, ``configuring``, ``configured`` or ``refused``; ``text``
    says more (probing try k of n, k of n objects, the refusal); ``configurations`` counts the
    times it was configured (each reboot adds one); ``cause``: why the current boot runs."""

    side: str
    node_id: int
    phase: str
    text: str
    configurations: int
    cause: str = ""

    def as_dict(self) -> dict[str, object]:
        return {"node": self.node_id, "phase": self.phase, "text": self.text,
                "configurations": self.configurations, "cause": self.cause}  # fmt: skip


@dataclass(frozen=True, slots=True)
class SetupReport:
    """Where both drives' boot stands; the loop may power them once both are ``configured``.

    ``waiting``: (side, node id, phase text) of a drive still waiting for its boot-up or being
    configured (:mod:`supervisor.actuation.drive_boot`).
    """

    configured: tuple[DriveConfigured, ...]
    refused: tuple[DriveConfigError, ...]
    waiting: tuple[tuple[str, int, str], ...] = ()
    phases: tuple[BootPhaseView, ...] = ()

    def phases_dict(self) -> dict[str, dict[str, object]]:
        """Each drive's boot phase, for ``status`` and the journal."""
        return {p.side: p.as_dict() for p in self.phases}

    def as_dict(self) -> dict[str, object]:
        out: dict[str, object] = {}
        for d in self.configured:
            out[d.side] = {
                "node": d.node_id,
                "phase": "configured",
                "dead_man": d.dead_man.describe(),
                "external_stop_chain": d.external_stop_chain,
                "boot_ms": round(d.boot_s * 1000.0, 1),
                "values": d.values,
            }
        for err in self.refused:
            out[f"refused_node_{err.node_id}"] = str(err)
        for side, node_id, phase in self.waiting:
            out[side] = {"node": node_id, "phase": phase}
        return out


_EDS_LINES = "_supervisor_eds_lines"  # attribute of a loaded dictionary: its EdsLines


def load_od(setup: DriveSetup, node_id: int) -> ObjectDictionary:
    """The drive's object dictionary from its EDS, read by :mod:`~supervisor.actuation.eds`
    (bounded, a regular file, well formed) before canopen parses it.

    Raises:
        DriveConfigError: the EDS is missing, unreadable or malformed (``EDS FILE:LINE: what``).
    """
    import io  # noqa: PLC0415

    import canopen  # noqa: PLC0415

    path = eds_path(setup)
    text = read_text(path, node_id)
    lines = check_text(text, path, node_id)
    source = io.StringIO(text)
    source.name = str(path)  # canopen picks the format by the name
    try:
        od = canopen.import_od(source, node_id)
    except Exception as exc:  # configparser and canopen raise many kinds on what a file says
        raise DriveConfigError(node_id, f"EDS {path}: {type(exc).__name__}: {exc}") from exc
    setattr(od, _EDS_LINES, lines)
    return od


def _eds_lines(od: ObjectDictionary) -> EdsLines:
    lines = getattr(od, _EDS_LINES, None)
    return lines if isinstance(lines, EdsLines) else EdsLines(Path("<EDS>"))


def _where_in_eds(od: ObjectDictionary, index: int, subindex: int) -> str:
    """``FILE:LINE`` of an object's section in the EDS it came from (``FILE`` alone if unknown)."""
    lines = _eds_lines(od)
    record = index in od and hasattr(od[index], "subindices")
    return lines.where(lines.section_line(index, subindex, record))


def _type_name(data_type: int) -> str:
    from canopen.objectdictionary import datatypes  # noqa: PLC0415

    names = {getattr(datatypes, n): n for n in dir(datatypes) if n.isupper()}
    return str(names.get(data_type, f"0x{data_type:04X}"))


def type_errors(cfg: CanConfig, setup: DriveSetup, node_id: int, od: ObjectDictionary) -> list[str]:
    """Objects the master writes, reads or maps whose EDS type cannot hold what it needs (pure)."""
    from canopen.objectdictionary import datatypes  # noqa: PLC0415

    needs: list[tuple[int, int, str, int | None, int | None]] = [  # index, sub, what, value, bits
        (0x1000, 0, "device type", None, 32),
        (0x1018, 1, "vendor id", None, 32),
        (0x1018, 2, "product code", None, 32),
    ]
    for w in planned_writes(cfg, setup, node_id, (1.0, 1.0), quick_stop_object(od)):
        needs.append((w.index, w.subindex, w.what, w.value, None))
    needs += [(comm, 1, "PDO COB-ID", None, 32) for comm in unused_pdos(od)]
    for pdo, layout in co.PDO_LAYOUTS.items():
        needs += [(i, s, f"mapped in {pdo.value.upper()}", None, _BITS[code]) for i, s, code in layout]
    errors: list[str] = []
    told: set[tuple[int, int]] = set()
    for index, subindex, what, value, bits in needs:
        if not _has(od, index, subindex) or (index, subindex) in told:
            continue  # a missing object is another check's message; one message per object
        var = _od_var(od, index, subindex)
        kind = "no type" if var.data_type is None else _type_name(var.data_type)
        where = _where_in_eds(od, index, subindex)
        at = f"0x{index:04X}:{subindex:02X} {what}: the EDS types it {kind} ({where})"
        before = len(errors)
        if var.data_type not in datatypes.INTEGER_TYPES:
            errors.append(f"{at}, not an integer")
        elif bits is not None and len(var) != bits:
            errors.append(f"{at}, the master needs {bits} bits")
        elif value is not None:
            try:
                var.encode_raw(value)
            except (struct.error, ValueError, TypeError, OverflowError):
                errors.append(f"{at}, too narrow for {value}")
        if len(errors) > before:
            told.add((index, subindex))
    return errors


def _od_var(od: ObjectDictionary, index: int, subindex: int) -> ODVariable:
    from canopen.objectdictionary import ODVariable  # noqa: PLC0415

    obj = od[index]
    return obj if isinstance(obj, ODVariable) else obj[subindex]


def _has(od: ObjectDictionary, index: int, subindex: int) -> bool:
    if index not in od:
        return False
    obj = od[index]
    return subindex == 0 if not hasattr(obj, "subindices") else subindex in obj.subindices


def dead_man(setup: DriveSetup, od: ObjectDictionary) -> DeadMan:
    """The drive's dead-man as configured (consumer heartbeat first, then the RPDO deadline)."""
    if setup.consumer_heartbeat_ms > 0 and _has(od, 0x1016, 1):
        return DeadMan(DeadManKind.CONSUMER_HEARTBEAT, setup.consumer_heartbeat_ms)
    if setup.rpdo_deadline_ms > 0 and _has(od, 0x1400, 5):
        return DeadMan(DeadManKind.RPDO_DEADLINE, setup.rpdo_deadline_ms)
    return DeadMan(DeadManKind.NONE)


def quick_stop_object(od: ObjectDictionary) -> int | None:
    """The object this drive's quick stop ramps with: 0x6085, else 0x6084, else ``None``.

    CiA 402 quick-stops on 0x6085; firmware without it (the ADI AGV controller) ramps a quick
    stop with the profile deceleration 0x6084.
    """
    for index in (0x6085, 0x6084):
        if _has(od, index, 0):
            return index
    return None


def _counts(geometry: BaseGeometry, linear: float, angular: float) -> int:
    """The larger |wheel value| (counts/s or counts/s²) for a body value (the map is linear)."""
    left, right = geometry.wheel_velocities(linear, angular)
    return max(abs(left), abs(right))


def planned_writes(
    cfg: CanConfig,
    setup: DriveSetup,
    node_id: int,
    max_speed: tuple[float, float],
    quick_stop_index: int | None = 0x6085,
) -> list[Write]:
    """Every write of step 3 onwards, in order (pure). ``max_speed``: the core's (m/s, rad/s);
    ``quick_stop_index``: :func:`quick_stop_object` of the drive's dictionary."""
    geometry = BaseGeometry.from_config(cfg)
    limits = cfg.limits
    writes = [Write(0x6060, 0, co.PROFILE_VELOCITY_MODE, "modes of operation")]
    for pdo, (comm, mapping) in _PDO_RECORDS.items():
        cob_id = co.pdo_cob_id(pdo, node_id)
        extra = TPDO_NO_RTR if pdo != co.Pdo.RPDO1 else 0
        name = pdo.value.upper()
        writes.append(Write(comm, 1, cob_id | extra | PDO_INVALID, f"{name} disable", packed=True))
        writes.append(Write(comm, 2, TRANSMISSION_EVENT_DRIVEN, f"{name} transmission type"))
        writes.append(Write(mapping, 0, 0, f"{name} mapping count"))
        layout = co.PDO_LAYOUTS[pdo]
        for sub, (index, subindex, code) in enumerate(layout, start=1):
            entry = index << 16 | subindex << 8 | _BITS[code]
            writes.append(Write(mapping, sub, entry, f"{name} mapping entry {sub}", packed=True))
        writes.append(Write(mapping, 0, len(layout), f"{name} mapping count"))
        if pdo == co.Pdo.RPDO1:
            if setup.rpdo_deadline_ms > 0:
                writes.append(Write(comm, 5, setup.rpdo_deadline_ms, "RPDO1 event timer (receive deadline)"))
        else:
            writes.append(Write(comm, 5, setup.tpdo_event_timer_ms, f"{name} event timer"))
        writes.append(Write(comm, 1, cob_id | extra, f"{name} enable", packed=True))
    writes.append(Write(0x1017, 0, setup.producer_heartbeat_ms, "producer heartbeat time"))
    if setup.consumer_heartbeat_ms > 0:
        value = cfg.supervisor_node_id << 16 | setup.consumer_heartbeat_ms
        writes.append(Write(0x1016, 1, value, "consumer heartbeat time", packed=True))
    max_wheel = math.ceil(_counts(geometry, *max_speed) * MAX_VELOCITY_MARGIN)
    accel = _counts(geometry, limits.max_linear_acceleration_mps2, limits.max_angular_acceleration_radps2)
    quick = _counts(geometry, limits.quick_stop_deceleration_mps2, 0.0)
    stop = _counts(geometry, limits.stop_deceleration_mps2, 0.0)
    if quick_stop_index == 0x6085:
        writes.append(Write(0x6085, 0, quick, "quick stop deceleration"))
    elif quick_stop_index == 0x6084:
        what = "profile deceleration = quick stop deceleration (no 0x6085)"
        writes.append(Write(0x6084, 0, max(quick, stop), what))
    optional = [
        (0x6007, ABORT_CONNECTION_QUICK_STOP, "abort connection option code"),
        (0x605A, QUICK_STOP_STAY, "quick stop option code"),
        (0x6083, accel, "profile acceleration"),
        (0x6084, stop, "profile deceleration"),
        (0x607F, max_wheel, "max profile velocity"),
    ]
    writes += [
        Write(index, 0, value, what, required=False)
        for index, value, what in optional
        if not (index == 0x6084 and quick_stop_index == 0x6084)
    ]
    return writes


@dataclass(frozen=True, slots=True)
class IdentityCheck:
    """The configured identity against what the EDS says the drive is (:func:`check_identity`)."""

    errors: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()


_IDENTITY = (
    (1, "vendor id", "vendor_id", "VendorNumber", "vendor_number"),
    (2, "product code", "product_code", "ProductNumber", "product_number"),
)


def check_identity(setup: DriveSetup, od: ObjectDictionary) -> IdentityCheck:
    """The configured ``vendor_id`` / ``product_code`` against the EDS (pure).

    The EDS says what the drive is twice: ``[DeviceInfo] VendorNumber / ProductNumber`` and the
    default values of 0x1018:01/02 (CiA 306 makes them the same; real files do not always agree:
    the ADI AGV controller's says ProductNumber=123 and 0x1018:02 = 0, and the drive reports 0).
    A configured value that is neither is an error here (the drive would be refused at boot, on
    its first day); one that is only one of two disagreeing statements is a note.
    """
    lines = _eds_lines(od)
    info = od.device_information
    errors: list[str] = []
    notes: list[str] = []
    for subindex, what, key, option, attribute in _IDENTITY:
        configured = int(getattr(setup, key))
        said: list[tuple[int, str]] = []
        stated = getattr(info, attribute, None)
        if isinstance(stated, int):
            where = lines.where(lines.option_line("DeviceInfo", option))
            said.append((stated, f"[DeviceInfo] {option}, {where}"))
        if _has(od, 0x1018, subindex):
            default = _od_var(od, 0x1018, subindex).default
            if isinstance(default, int):
                line = lines.option_line(f"1018sub{subindex:X}", "DefaultValue")
                where = lines.where(line or lines.section_line(0x1018, subindex, True))
                said.append((default, f"0x1018:{subindex:02X} DefaultValue, {where}"))
        if not said:
            continue
        sources: dict[int, list[str]] = {}
        for value, source in said:
            sources.setdefault(value, []).append(source)
        told = " and ".join(f"0x{value:08X} ({'; '.join(where)})" for value, where in sources.items())
        head = f"0x1018:{subindex:02X} {what}: {key} 0x{configured:08X}"
        if all(value != configured for value, _ in said):
            errors.append(f"{head}, but the EDS says {told}: the drive would be refused at boot")
        elif len(sources) > 1:
            notes.append(
                f"{head} is one of the EDS's disagreeing statements {told}; the drive's answer decides"
            )
    return IdentityCheck(tuple(errors), tuple(notes))


def static_errors(cfg: CanConfig, setup: DriveSetup, node_id: int, od: ObjectDictionary) -> list[str]:
    """What refuses this drive before any bus traffic: required objects the EDS lacks, no dead-man."""
    errors = []
    if quick_stop_object(od) is None:
        errors.append(
            f"0x6085 quick stop deceleration: not in the EDS {eds_path(setup)}, nor the profile "
            "deceleration 0x6084 a drive without it quick-stops with: the configured "
            "can.limits.quick_stop_deceleration_mps2 cannot be set in this drive"
        )
    for write in planned_writes(cfg, setup, node_id, (1.0, 1.0), quick_stop_object(od)):
        if write.required and not _has(od, write.index, write.subindex):
            errors.append(f"{write.where()} {write.what}: required, but not in the EDS {eds_path(setup)}")
    for index, what in ((0x1000, "device type"), (0x1018, "identity")):
        if index not in od:
            errors.append(f"0x{index:04X} {what}: required, but not in the EDS {eds_path(setup)}")
    errors += type_errors(cfg, setup, node_id, od)
    errors += check_identity(setup, od).errors
    if dead_man(setup, od).kind == DeadManKind.NONE and not setup.external_stop_chain:
        errors.append(
            "no dead-man: nothing on this drive stops it when the supervisor dies (no consumer "
            "heartbeat 0x1016, no RPDO deadline); wire a stop chain (e.g. safe torque off on a "
            "hardware e-stop) and declare it with external_stop_chain: true"
        )
    return errors


_ODD_ANSWERS: tuple[type[Exception], ...] = (struct.error, IndexError, ValueError, TypeError)


def describe_abort(exc: Exception) -> str:
    """``SDO abort 0x06020000 (Object does not exist)`` or the timeout / communication text."""
    from canopen.sdo.exceptions import SdoAbortedError  # noqa: PLC0415

    if isinstance(exc, SdoAbortedError):
        text = SdoAbortedError.CODES.get(exc.code, "unknown abort code")
        return f"SDO abort 0x{exc.code:08X} ({text})"
    return f"SDO failed: {exc}"


#: what a drive may say to an upload of an integer object: at most this many bytes (8 for the
#: widest integer type); a drive that keeps sending segments beyond it is refused, not followed
MAX_UPLOAD_BYTES = 8
_SDO_ABORT_LENGTH = 0x06070010  # "data type does not match, length of service parameter does not match"


def _odd_answer(exc: Exception) -> bool:
    """An exception from canopen's SDO client that means the drive answered something malformed
    (canopen unpacks frames without checking their length)."""
    return isinstance(exc, _ODD_ANSWERS)


class Sdo:
    """Read/write one drive's objects through canopen's SDO client, with errors that name them.

    Every answer is checked: an abort, a timeout, a malformed or short frame, a wrong toggle bit,
    more data than the object's type holds (an endless segmented upload is cut off) or less:
    :class:`DriveConfigError` naming node and object, never an exception of canopen's.
    """

    def __init__(self, node: canopen.RemoteNode, od: ObjectDictionary) -> None:
        self._node = node
        self._od = od

    def _var(self, index: int, subindex: int) -> ODVariable:
        from canopen.objectdictionary import ODVariable  # noqa: PLC0415

        obj = self._od[index]
        return obj if isinstance(obj, ODVariable) else obj[subindex]

    @property
    def node_id(self) -> int:
        return int(self._node.id or 0)

    def _failed(self, doing: str, exc: Exception) -> DriveConfigError:
        from canopen.sdo.exceptions import SdoCommunicationError  # noqa: PLC0415

        if isinstance(exc, SdoCommunicationError) and "No SDO response" in str(exc):
            return DriveSilentError(self.node_id, f"{doing}: {describe_abort(exc)}")
        if _odd_answer(exc):
            return DriveConfigError(self.node_id, f"{doing}: malformed SDO answer ({exc})")
        return DriveConfigError(self.node_id, f"{doing}: {describe_abort(exc)}")

    def _upload(self, index: int, subindex: int, doing: str) -> bytes:
        from canopen.sdo.exceptions import SdoError  # noqa: PLC0415

        try:
            with self._node.sdo.open(index, subindex, buffering=0) as fp:
                size_given = fp.size is not None
                data = b""
                while len(data) <= MAX_UPLOAD_BYTES and (chunk := fp.read(7)):
                    data += bytes(chunk)
                if len(data) > MAX_UPLOAD_BYTES:
                    self._node.sdo.abort(_SDO_ABORT_LENGTH)
                    raise DriveConfigError(
                        self.node_id, f"{doing}: the drive sends more than {MAX_UPLOAD_BYTES} bytes"
                    )
        except DriveConfigError:
            raise
        except (SdoError, struct.error, IndexError, ValueError, TypeError) as exc:
            raise self._failed(doing, exc) from exc
        want = len(self._var(index, subindex)) // 8
        if not size_given and len(data) == 4 and want < 4:  # expedited, size not indicated: 4 bytes
            data = data[:want]
        if len(data) != want:
            raise DriveConfigError(
                self.node_id, f"{doing}: answered {len(data)} bytes, its type has {want}"
            )
        return data

    def read(self, index: int, subindex: int, what: str) -> int:
        doing = f"reading 0x{index:04X}:{subindex:02X} {what}"
        raw = self._upload(index, subindex, doing)
        value = self._var(index, subindex).decode_raw(raw)
        if not isinstance(value, int):
            raise DriveConfigError(self.node_id, f"0x{index:04X}:{subindex:02X} {what}: not an integer")
        return value

    def write(self, w: Write) -> int:
        from canopen.sdo.exceptions import SdoError  # noqa: PLC0415

        var = self._var(w.index, w.subindex)
        doing = f"writing {w.where()} {w.what} = {w.show(w.value)}"
        try:
            self._node.sdo.download(w.index, w.subindex, var.encode_raw(w.value))
        except (SdoError, struct.error, IndexError, ValueError, TypeError) as exc:
            raise self._failed(doing, exc) from exc
        back = self.read(w.index, w.subindex, w.what)
        if back != w.value:
            raise DriveConfigError(
                self.node_id, f"{w.where()} {w.what}: wrote {w.show(w.value)}, read back {w.show(back)}"
            )
        return back


def unused_pdos(od: ObjectDictionary) -> list[int]:
    """Communication parameter records (0x1400ff RPDOs, 0x1800ff TPDOs) of the PDOs the loop does
    not use: disabled at boot so that the loop's PDOs are the only command and status path."""
    used = {comm for comm, _ in _PDO_RECORDS.values()}
    return [
        index
        for index in [*range(0x1400, 0x1600), *range(0x1800, 0x1A00)]
        if index not in used and _has(od, index, 1)
    ]


def _disable_pdo(sdo: Sdo, comm: int) -> int:
    """Set bit 31 (not valid) of one PDO's COB-ID, read back; the rest of the COB-ID is kept."""
    kind = "RPDO" if comm < 0x1800 else "TPDO"
    name = f"{kind}{(comm & 0x1FF) + 1} COB-ID"
    cob_id = sdo.read(comm, 1, name)
    if cob_id & PDO_INVALID:
        return cob_id
    return sdo.write(Write(comm, 1, cob_id | PDO_INVALID, f"{name} disable (not used)", packed=True))


@dataclass(frozen=True, slots=True)
class BootHooks:
    """How a boot attempt reports progress and is stopped (the boot process's thread passes them).

    ``progress(done, total)`` after each object; ``check()`` before each SDO transfer raises
    :class:`BootInterruptedError` or :class:`DriveConfigError` (the boot time limit); ``send_nmt(frame)``
    sends an NMT command on the boot bus (and tells the tick's edge that it is ours).
    """

    progress: Callable[[int, int], None]
    check: Callable[[], None]
    send_nmt: Callable[[co.Frame], None]


def configure_drive(
    network: canopen.Network,
    cfg: CanConfig,
    *,
    side: str,
    node_id: int,
    setup: DriveSetup,
    max_speed: tuple[float, float],
    hooks: BootHooks,
) -> DriveConfigured:
    """Configure one drive (the module docstring's steps), then NMT start it.

    Raises:
        DriveConfigError: the drive is refused (:class:`DriveSilentError`: it did not answer at all).
        BootInterruptedError: ``hooks.check`` stopped it.
    """
    start = time.monotonic()
    od = load_od(setup, node_id)
    errors = static_errors(cfg, setup, node_id, od)
    if errors:
        raise DriveConfigError(node_id, errors[0])
    node = network.add_node(node_id, od)
    node.sdo.RESPONSE_TIMEOUT = cfg.sdo_timeout_s
    node.sdo.MAX_RETRIES = 2
    sdo = Sdo(node, od)
    writes = [
        w
        for w in planned_writes(cfg, setup, node_id, max_speed, quick_stop_object(od))
        if w.required or _has(od, w.index, w.subindex)
    ]
    unused = unused_pdos(od)
    total = len(writes) + len(unused)
    try:
        hooks.check()
        hooks.send_nmt(co.encode_nmt(co.NmtCommand.ENTER_PRE_OPERATIONAL, node_id))
        device_type = sdo.read(0x1000, 0, "device type")
        if device_type & 0xFFFF != CIA402_PROFILE:
            raise DriveConfigError(node_id, f"0x1000:00 device type 0x{device_type:08X} is not CiA 402")
        identity = ((1, "vendor id", setup.vendor_id), (2, "product code", setup.product_code))
        for subindex, what, expected in identity:
            hooks.check()
            found = sdo.read(0x1018, subindex, what)
            if found != expected:
                wanted = f"the config expects 0x{expected:08X}"
                raise DriveConfigError(node_id, f"0x1018:{subindex:02X} {what} 0x{found:08X}, {wanted}")
        values: dict[str, int] = {}
        hooks.progress(0, total)
        for write in writes:
            hooks.check()
            values[f"{write.where()} {write.what}"] = sdo.write(write)
            hooks.progress(len(values), total)
        for k, comm in enumerate(unused, start=1):
            hooks.check()
            values[f"0x{comm:04X}:01 unused PDO COB-ID"] = _disable_pdo(sdo, comm)
            hooks.progress(len(writes) + k, total)
        hooks.check()
        hooks.send_nmt(co.encode_nmt(co.NmtCommand.START, node_id))
    finally:
        network.nodes.pop(node_id, None)
    return DriveConfigured(
        side, node_id, dead_man(setup, od), setup.external_stop_chain, values, time.monotonic() - start
    )
