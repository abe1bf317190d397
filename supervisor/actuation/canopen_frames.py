"""CANopen frames of the two wheel drives: NMT, heartbeat, EMCY and the loop's PDO mapping. Pure.

The tick path encodes and decodes its PDOs here, as pure functions over one mapping written down
as data (:data:`PDO_LAYOUTS`), and not through ``canopen.RemoteNode.pdo``: no threads, no
SDO round trips, nothing that can half-fail inside a tick. The drives get this mapping at boot:
:mod:`supervisor.actuation.drive_setup` writes it into each drive by SDO (and reads it back)
before the loop starts, whatever the drive's defaults were. ``config/cia402_drive.eds`` (the
simulated drive) has it as its default too; a test checks that. The canopen library is used
for the object dictionary (names for decoding and the demo), the boot SDO client and the EMCY
error-code texts.

Mapping (little-endian, CiA 301 predefined connection set, node id ``n``):

===========  =======  ==========================================================  ====
PDO          COB-ID   objects                                                      DLC
===========  =======  ==========================================================  ====
RPDO1        0x200+n  controlword 0x6040 u16, modes of operation 0x6060 i8,          7
                      target velocity 0x60FF i32
TPDO1        0x180+n  statusword 0x6041 u16, modes of operation display 0x6061 i8,  7
                      velocity actual 0x606C i32
TPDO2        0x280+n  position actual 0x6064 i32                                      4
===========  =======  ==========================================================  ====
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum, StrEnum

from canopen.emcy import EmcyError

PROFILE_VELOCITY_MODE = 3  # 0x6060 = 3


@dataclass(frozen=True, slots=True)
class Frame:
    """A classic CAN data frame as the pure codecs see it (the edge wraps it in ``can.Message``)."""

    arbitration_id: int
    data: bytes


class NmtState(IntEnum):
    """NMT states a heartbeat (0x700+n) reports (CiA 301)."""

    BOOT_UP = 0x00
    STOPPED = 0x04
    OPERATIONAL = 0x05
    PRE_OPERATIONAL = 0x7F


class NmtCommand(IntEnum):
    """NMT command specifiers (COB-ID 0x000, byte 0)."""

    START = 0x01
    STOP = 0x02
    ENTER_PRE_OPERATIONAL = 0x80
    RESET_NODE = 0x81
    RESET_COMMUNICATION = 0x82


class Pdo(StrEnum):
    """The PDOs in the fixed mapping."""

    RPDO1 = "rpdo1"
    TPDO1 = "tpdo1"
    TPDO2 = "tpdo2"


#: COB-ID base per PDO (add the node id)
PDO_COB_BASE: dict[Pdo, int] = {Pdo.RPDO1: 0x200, Pdo.TPDO1: 0x180, Pdo.TPDO2: 0x280}

#: mapped objects per PDO: (index, subindex, struct code), in order
PDO_LAYOUTS: dict[Pdo, tuple[tuple[int, int, str], ...]] = {
    Pdo.RPDO1: ((0x6040, 0, "H"), (0x6060, 0, "b"), (0x60FF, 0, "i")),
    Pdo.TPDO1: ((0x6041, 0, "H"), (0x6061, 0, "b"), (0x606C, 0, "i")),
    Pdo.TPDO2: ((0x6064, 0, "i"),),
}

#: COB-ID bases of RPDO1..4 in the predefined connection set: commands to a drive, which only the
#: supervisor sends (it maps RPDO1; a frame on any of them from elsewhere is a foreign command)
RPDO_COB_BASES = (0x200, 0x300, 0x400, 0x500)

NMT_COB_ID = 0x000
EMCY_COB_BASE = 0x080
HEARTBEAT_COB_BASE = 0x700


def _struct(pdo: Pdo) -> struct.Struct:
    return struct.Struct("<" + "".join(code for _, _, code in PDO_LAYOUTS[pdo]))


_STRUCTS = {pdo: _struct(pdo) for pdo in Pdo}


def pdo_cob_id(pdo: Pdo, node_id: int) -> int:
    return PDO_COB_BASE[pdo] + node_id


@dataclass(frozen=True, slots=True)
class Rpdo1:
    """Command PDO of one drive."""

    controlword: int
    target_velocity: int  # counts/s
    mode: int = PROFILE_VELOCITY_MODE


@dataclass(frozen=True, slots=True)
class Tpdo1:
    """Status PDO of one drive."""

    statusword: int
    velocity_actual: int  # counts/s
    mode_display: int = PROFILE_VELOCITY_MODE


@dataclass(frozen=True, slots=True)
class Tpdo2:
    """Position PDO of one drive."""

    position_actual: int  # counts


@dataclass(frozen=True, slots=True)
class Emcy:
    """An emergency message (0x80+n)."""

    node_id: int
    error_code: int
    error_register: int
    manufacturer: bytes = b"\x00" * 5

    @property
    def is_reset(self) -> bool:
        """Code 0x0000 means "error reset / no error": the drive's errors are gone."""
        return self.error_code == 0

    def description(self) -> str:
        return EmcyError(self.error_code, self.error_register, self.manufacturer, 0.0).get_desc() or "unknown"


def _pack(pdo: Pdo, node_id: int, *values: int) -> Frame:
    return Frame(pdo_cob_id(pdo, node_id), _STRUCTS[pdo].pack(*values))


def _unpack(pdo: Pdo, data: bytes) -> tuple[int, ...] | None:
    layout = _STRUCTS[pdo]
    return layout.unpack(data) if len(data) == layout.size else None


def encode_rpdo1(node_id: int, pdo: Rpdo1) -> Frame:
    """RPDO1 of ``node_id``.

    Raises:
        struct.error: a value does not fit its object's type.
    """
    return _pack(Pdo.RPDO1, node_id, pdo.controlword, pdo.mode, pdo.target_velocity)


def decode_rpdo1(data: bytes) -> Rpdo1 | None:
    """RPDO1 payload, or ``None`` when the length is wrong."""
    values = _unpack(Pdo.RPDO1, data)
    return None if values is None else Rpdo1(controlword=values[0], mode=values[1], target_velocity=values[2])


def encode_tpdo1(node_id: int, pdo: Tpdo1) -> Frame:
    """TPDO1 of ``node_id`` (drive side).

    Raises:
        struct.error: a value does not fit its object's type.
    """
    return _pack(Pdo.TPDO1, node_id, pdo.statusword, pdo.mode_display, pdo.velocity_actual)


def decode_tpdo1(data: bytes) -> Tpdo1 | None:
    """TPDO1 payload, or ``None`` when the length is wrong."""
    values = _unpack(Pdo.TPDO1, data)
    return (
        None
        if values is None
        else Tpdo1(statusword=values[0], mode_display=values[1], velocity_actual=values[2])
    )


def encode_tpdo2(node_id: int, pdo: Tpdo2) -> Frame:
    """TPDO2 of ``node_id`` (drive side).

    Raises:
        struct.error: the position does not fit an int32.
    """
    return _pack(Pdo.TPDO2, node_id, pdo.position_actual)


def decode_tpdo2(data: bytes) -> Tpdo2 | None:
    """TPDO2 payload, or ``None`` when the length is wrong."""
    values = _unpack(Pdo.TPDO2, data)
    return None if values is None else Tpdo2(position_actual=values[0])


def encode_nmt(command: NmtCommand, node_id: int) -> Frame:
    """NMT command to one node (``node_id`` 0 addresses all nodes)."""
    return Frame(NMT_COB_ID, bytes((int(command), node_id)))


def decode_nmt(data: bytes) -> tuple[NmtCommand, int] | None:
    """(command, node id) of an NMT frame, or ``None`` when malformed."""
    if len(data) != 2:
        return None
    try:
        return NmtCommand(data[0]), data[1]
    except ValueError:
        return None


def encode_heartbeat(node_id: int, state: NmtState) -> Frame:
    return Frame(HEARTBEAT_COB_BASE + node_id, bytes((int(state),)))


def decode_heartbeat(data: bytes) -> NmtState | None:
    """NMT state of a heartbeat (toggle bit ignored), or ``None`` when malformed."""
    if len(data) != 1:
        return None
    try:
        return NmtState(data[0] & 0x7F)
    except ValueError:
        return None


def encode_emcy(emcy: Emcy) -> Frame:
    """EMCY frame (drive side).

    Raises:
        struct.error: a field is out of range.
    """
    manufacturer = emcy.manufacturer[:5].ljust(5, b"\x00")
    return Frame(
        EMCY_COB_BASE + emcy.node_id, struct.pack("<HB", emcy.error_code, emcy.error_register) + manufacturer
    )


def decode_emcy(node_id: int, data: bytes) -> Emcy | None:
    """EMCY payload of ``node_id``, or ``None`` when malformed."""
    if len(data) != 8:
        return None
    code, register = struct.unpack_from("<HB", data)
    return Emcy(node_id, code, register, bytes(data[3:8]))
