"""The supervisor's own frames (``config/supervisor.dbc``), encoded and decoded with cantools.

Every message carries a rolling ``Counter`` and a ``Crc`` (CRC-8 SAE J1850 over the payload bytes
before it), so a receiver can tell a fresh, intact frame from a repeated or corrupted one. The
DBC defines the layout; the frame ids come from the ``can:`` config (the DBC holds the defaults).

Pure apart from :func:`load_codec`, which reads the DBC once at set-up.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import Generic, TypeVar

import cantools
from cantools.database.can import Database, Message

from supervisor.actuation.canopen_frames import Frame
from supervisor.config.can import CanConfig
from supervisor.vocabulary import Fault, State

DEFAULT_DBC = Path(__file__).resolve().parents[2] / "config" / "supervisor.dbc"


class Cause(IntEnum):
    """Cause codes of SupervisorHeartbeat and EStop (value table ``Cause`` in the DBC)."""

    NONE = 0
    STARTUP = 1
    ESTOP_GESTURE = 2
    PERSON_IN_PROTECTIVE_ZONE = 3
    STALE_EVIDENCE = 4
    CAMERA_STALL = 5
    PERCEPTION_ERROR = 6
    BUS_ERROR = 7
    DRIVE_HEARTBEAT_LOST = 8
    DRIVE_FAULT = 9
    SHUTDOWN = 10
    INTERNAL_ERROR = 11
    PERSON_IN_WARNING_ZONE = 12
    REMOTE_ESTOP = 13
    DRIVE_CONFIG = 14
    OTHER = 255

    @classmethod
    def from_text(cls, cause: str | None) -> Cause:
        """Code of a core cause string; a cause this table does not know is ``OTHER``."""
        if not cause:
            return cls.NONE
        try:
            return cls[cause.upper()]
        except KeyError:
            return cls.OTHER


STATE_CODES: dict[State, int] = {
    State.IDLE: 0,
    State.CONFIRMING: 1,
    State.EXECUTING: 2,
    State.HOME: 3,
    State.ESTOP: 4,
}
FAULT_BITS: dict[Fault, int] = {fault: 1 << i for i, fault in enumerate(Fault)}


def crc8_j1850(data: bytes) -> int:
    """CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xor-out 0xFF; check value of b"123456789" is 0x4B)."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


@dataclass(frozen=True, slots=True)
class HeartbeatFields:
    """Decoded SupervisorHeartbeat."""

    state: State
    cause: Cause
    speed_scale: float
    faults: frozenset[Fault]
    latched: bool
    motion_allowed: bool
    counter: int


@dataclass(frozen=True, slots=True)
class EStopFields:
    """Decoded EStop."""

    cause: Cause
    latched: bool
    counter: int


@dataclass(frozen=True, slots=True)
class ResetFields:
    """Decoded ResetRequest."""

    pressed: bool
    counter: int


T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class Checked(Generic[T]):
    """A decoded payload plus whether its CRC matched."""

    fields: T
    crc_ok: bool


class SupervisorFrameCodec:
    """Encodes and decodes the three supervisor messages on the configured ids."""

    def __init__(self, database: Database, cfg: CanConfig) -> None:
        self._heartbeat = database.get_message_by_name("SupervisorHeartbeat")
        self._estop = database.get_message_by_name("EStop")
        self._reset = database.get_message_by_name("ResetRequest")
        self.heartbeat_id = cfg.heartbeat_frame_id
        self.estop_id = cfg.estop_frame_id
        self.reset_id = cfg.reset_panel_frame_id

    @property
    def names(self) -> dict[int, str]:
        """Message name per configured frame id."""
        return {
            self.heartbeat_id: "SupervisorHeartbeat",
            self.estop_id: "EStop",
            self.reset_id: "ResetRequest",
        }

    @staticmethod
    def _seal(message: Message, signals: dict[str, float | int | str]) -> bytes:
        raw = bytearray(message.encode({**signals, "Crc": 0}, scaling=True, strict=True))
        raw[-1] = crc8_j1850(bytes(raw[:-1]))
        return bytes(raw)

    @staticmethod
    def _open(message: Message, data: bytes) -> tuple[dict[str, object], bool] | None:
        if len(data) != message.length:
            return None
        try:
            decoded = message.decode(data, decode_choices=False, scaling=True)
        except Exception:  # cantools raises a handful of types for a malformed payload
            return None
        if not isinstance(decoded, dict):
            return None
        return dict(decoded), crc8_j1850(data[:-1]) == data[-1]

    def encode_heartbeat(self, fields: HeartbeatFields) -> Frame:
        """SupervisorHeartbeat on its configured id.

        Raises:
            cantools.database.EncodeError: a field is out of its signal's range.
        """
        fault_mask = 0
        for fault in fields.faults:
            fault_mask |= FAULT_BITS[fault]
        data = self._seal(
            self._heartbeat,
            {
                "State": STATE_CODES[fields.state],
                "Latched": int(fields.latched),
                "MotionAllowed": int(fields.motion_allowed),
                "Cause": int(fields.cause),
                "SpeedScale": round(min(max(fields.speed_scale, 0.0), 1.0) * 200) / 200,
                "Faults": fault_mask,
                "Counter": fields.counter % 256,
            },
        )
        return Frame(self.heartbeat_id, data)

    def decode_heartbeat(self, data: bytes) -> Checked[HeartbeatFields] | None:
        """SupervisorHeartbeat payload, or ``None`` when malformed."""
        opened = self._open(self._heartbeat, data)
        if opened is None:
            return None
        sig, crc_ok = opened
        states = {code: state for state, code in STATE_CODES.items()}
        state_code = _int(sig["State"])
        if state_code not in states:
            return None
        mask = _int(sig["Faults"])
        return Checked(
            HeartbeatFields(
                state=states[state_code],
                cause=_cause(sig["Cause"]),
                speed_scale=round(_float(sig["SpeedScale"]) * 200) / 200,  # exactly the 0.005 grid
                faults=frozenset(f for f, bit in FAULT_BITS.items() if mask & bit),
                latched=bool(sig["Latched"]),
                motion_allowed=bool(sig["MotionAllowed"]),
                counter=_int(sig["Counter"]),
            ),
            crc_ok,
        )

    def encode_estop(self, fields: EStopFields) -> Frame:
        """EStop on its configured id.

        Raises:
            cantools.database.EncodeError: a field is out of its signal's range.
        """
        data = self._seal(
            self._estop,
            {"Cause": int(fields.cause), "Latched": int(fields.latched), "Counter": fields.counter % 256},
        )
        return Frame(self.estop_id, data)

    def decode_estop(self, data: bytes) -> Checked[EStopFields] | None:
        """EStop payload, or ``None`` when malformed."""
        opened = self._open(self._estop, data)
        if opened is None:
            return None
        sig, crc_ok = opened
        return Checked(EStopFields(_cause(sig["Cause"]), bool(sig["Latched"]), _int(sig["Counter"])), crc_ok)

    def encode_reset(
        self, fields: ResetFields, *, frame_id: int | None = None, corrupt_crc: bool = False
    ) -> Frame:
        """ResetRequest as an operator panel sends it (tests and tools; the supervisor only decodes).

        Raises:
            cantools.database.EncodeError: a field is out of its signal's range.
        """
        data = bytearray(
            self._seal(self._reset, {"Pressed": int(fields.pressed), "Counter": fields.counter % 256})
        )
        if corrupt_crc:
            data[-1] ^= 0x5A
        return Frame(self.reset_id if frame_id is None else frame_id, bytes(data))

    def decode_reset(self, data: bytes) -> Checked[ResetFields] | None:
        """ResetRequest payload, or ``None`` when malformed."""
        opened = self._open(self._reset, data)
        if opened is None:
            return None
        sig, crc_ok = opened
        return Checked(ResetFields(bool(sig["Pressed"]), _int(sig["Counter"])), crc_ok)


def _int(value: object) -> int:
    if isinstance(value, (int, float)):
        return int(value)
    raise TypeError(f"not a number: {value!r}")


def _cause(value: object) -> Cause:
    try:
        return Cause(_int(value))
    except ValueError:
        return Cause.OTHER


def _float(value: object) -> float:
    if isinstance(value, (int, float)):
        return float(value)
    raise TypeError(f"not a number: {value!r}")


def load_codec(cfg: CanConfig, dbc_path: Path = DEFAULT_DBC) -> SupervisorFrameCodec:
    """Read the DBC and build the codec for the configured ids (set-up path).

    Raises:
        FileNotFoundError: the DBC file is missing.
        cantools.database.UnsupportedDatabaseFormatError: the file is not a valid DBC.
    """
    database = cantools.database.load_file(str(dbc_path))
    if not isinstance(database, Database):
        raise TypeError(f"{dbc_path}: not a CAN database")
    return SupervisorFrameCodec(database, cfg)
