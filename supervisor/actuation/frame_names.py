"""Human-readable decoding of every frame on the bus: the DBC for the supervisor's own frames,
the CANopen object names (from ``config/cia402_drive.eds`` via ``canopen``) for the drives'.

Used by ``gesture-supervisor demo`` and handy in tests; not on the tick path of the daemon.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import canopen

from supervisor.actuation import canopen_frames as co
from supervisor.actuation.cia402 import Controlword, decode_statusword
from supervisor.actuation.eds import PROJECT_EDS
from supervisor.actuation.supervisor_frames import SupervisorFrameCodec

DEFAULT_EDS = PROJECT_EDS
SDO_RESPONSE_BASE = 0x580  # server -> client
SDO_REQUEST_BASE = 0x600  # client -> server


@dataclass(frozen=True, slots=True)
class Described:
    """A decoded frame: ``kind`` groups periodic frames, ``content`` is what changes matter for."""

    kind: str  # e.g. "RPDO1 node 1", "SupervisorHeartbeat"
    content: str  # the decoded values without counters and CRCs
    text: str  # everything, for printing


@lru_cache(maxsize=4)
def object_names(eds: Path = DEFAULT_EDS) -> dict[int, str]:
    """Object index -> parameter name from the drive's EDS (read once).

    Raises:
        OSError: the EDS cannot be read.
    """
    od = canopen.import_od(str(eds), node_id=1)
    return {obj.index: obj.name for obj in od.values()}


def _controlword_name(value: int) -> str:
    try:
        return Controlword(value).name
    except ValueError:
        return "?"


class FrameDescriber:
    """Decodes frames for people (see the module docstring)."""

    def __init__(
        self, codec: SupervisorFrameCodec, node_names: dict[int, str], eds: Path = DEFAULT_EDS
    ) -> None:
        self._codec = codec
        self._nodes = node_names  # node id -> "left" / "right"
        self._names = object_names(eds)

    def _sdo(self, request: bool, data: bytes) -> str:
        """An expedited SDO frame (the boot configuration uses nothing else)."""
        command, index, subindex = data[0] & 0xE0, int.from_bytes(data[1:3], "little"), data[3]
        where = f"0x{index:04X}:{subindex:02X} {self._names.get(index, '?')}"
        value = int.from_bytes(data[4:8], "little")
        if command == 0x80:
            return f"abort {where}: 0x{value:08X}"
        if request:
            return f"write {where} = 0x{value:X}" if command == 0x20 else f"read {where}"
        return f"value {where} = 0x{value:X}" if command == 0x40 else f"ok {where}"

    def _obj(self, index: int) -> str:
        return f"0x{index:04X} {self._names.get(index, '?')}"

    def describe(self, arbitration_id: int, data: bytes) -> Described:
        """Decode one frame; anything unknown is shown as raw hex."""
        codec = self._codec
        if arbitration_id == codec.heartbeat_id:
            hb = codec.decode_heartbeat(data)
            if hb is not None:
                f = hb.fields
                faults = ",".join(sorted(x.value for x in f.faults)) or "-"
                content = (
                    f"state={f.state.value} cause={f.cause.name.lower()} latched={int(f.latched)} "
                    f"motion_allowed={int(f.motion_allowed)} speed_scale={f.speed_scale:.2f} faults={faults}"
                )
                return Described(
                    "SupervisorHeartbeat", content, f"SupervisorHeartbeat {content} counter={f.counter}"
                )
        if arbitration_id == codec.estop_id:
            es = codec.decode_estop(data)
            if es is not None:
                content = f"cause={es.fields.cause.name.lower()} latched={int(es.fields.latched)}"
                return Described("EStop", content, f"EStop {content} counter={es.fields.counter}")
        if arbitration_id == codec.reset_id:
            rr = codec.decode_reset(data)
            if rr is not None:
                content = f"pressed={int(rr.fields.pressed)} crc_ok={int(rr.crc_ok)}"
                return Described(
                    "ResetRequest", content, f"ResetRequest {content} counter={rr.fields.counter}"
                )
        if arbitration_id == co.NMT_COB_ID:
            nmt = co.decode_nmt(data)
            if nmt is not None:
                content = f"{nmt[0].name} node {nmt[1]}"
                return Described("NMT", content, f"NMT {content}")
        return self._describe_drive(arbitration_id, data)

    def _describe_drive(self, arbitration_id: int, data: bytes) -> Described:
        function, node = arbitration_id & 0x780, arbitration_id & 0x07F
        side = self._nodes.get(node)
        who = f"node {node} ({side})" if side else f"node {node}"
        if side is not None:
            if function == co.PDO_COB_BASE[co.Pdo.RPDO1] and (r := co.decode_rpdo1(data)) is not None:
                content = (
                    f"{self._obj(0x6040)}=0x{r.controlword:04X} {_controlword_name(r.controlword)}, "
                    f"{self._obj(0x6060)}={r.mode}, {self._obj(0x60FF)}={r.target_velocity}"
                )
                return Described(f"RPDO1 {who}", content, f"RPDO1 {who}: {content}")
            if function == co.PDO_COB_BASE[co.Pdo.TPDO1] and (t := co.decode_tpdo1(data)) is not None:
                state = decode_statusword(t.statusword)
                content = f"{state.value if state else '?'}, mode {t.mode_display}"
                text = (
                    f"TPDO1 {who}: {self._obj(0x6041)}=0x{t.statusword:04X} {state.value if state else '?'}, "
                    f"{self._obj(0x6061)}={t.mode_display}, {self._obj(0x606C)}={t.velocity_actual}"
                )
                return Described(f"TPDO1 {who}", content, text)
            if function == co.PDO_COB_BASE[co.Pdo.TPDO2] and (p := co.decode_tpdo2(data)) is not None:
                text = f"TPDO2 {who}: {self._obj(0x6064)}={p.position_actual}"
                return Described(f"TPDO2 {who}", "", text)
            if function == co.HEARTBEAT_COB_BASE and (h := co.decode_heartbeat(data)) is not None:
                return Described(f"Heartbeat {who}", h.name, f"Heartbeat {who}: {h.name}")
            if function in (SDO_REQUEST_BASE, SDO_RESPONSE_BASE) and len(data) == 8:
                content = self._sdo(function == SDO_REQUEST_BASE, data)
                return Described(f"SDO {who}", content, f"SDO {who}: {content}")
            if function == co.EMCY_COB_BASE and (e := co.decode_emcy(node, data)) is not None:
                content = f"0x{e.error_code:04X} {e.description() if e.error_code else 'error reset'}"
                return Described(f"EMCY {who}", content, f"EMCY {who}: {content}")
        raw = data.hex(" ")
        return Described(f"0x{arbitration_id:03X}", raw, f"0x{arbitration_id:03X} [{len(data)}] {raw}")
