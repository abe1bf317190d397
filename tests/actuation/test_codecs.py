"""Frame encode/decode round trips (hypothesis), the PDO mapping against the EDS, CRC, DBC."""

from __future__ import annotations

from pathlib import Path

import canopen
import cantools
import pytest
from hypothesis import given
from hypothesis import strategies as st

from supervisor.actuation import canopen_frames as co
from supervisor.actuation.frame_names import DEFAULT_EDS, FrameDescriber
from supervisor.actuation.supervisor_frames import (
    DEFAULT_DBC,
    FAULT_BITS,
    Cause,
    EStopFields,
    HeartbeatFields,
    ResetFields,
    crc8_j1850,
    load_codec,
)
from supervisor.config.can import CanConfig
from supervisor.core.rules import RULES
from supervisor.vocabulary import Fault, State

INT32 = st.integers(-(1 << 31), (1 << 31) - 1)
U16 = st.integers(0, 0xFFFF)
I8 = st.integers(-128, 127)
NODE = st.integers(1, 127)
CODEC = load_codec(CanConfig())


@given(NODE, U16, INT32, I8)
def test_rpdo1_round_trip(node: int, controlword: int, velocity: int, mode: int) -> None:
    frame = co.encode_rpdo1(node, co.Rpdo1(controlword, velocity, mode))
    assert frame.arbitration_id == 0x200 + node and len(frame.data) == 7
    assert co.decode_rpdo1(frame.data) == co.Rpdo1(controlword, velocity, mode)


@given(NODE, U16, INT32, I8, INT32)
def test_tpdo_round_trips(node: int, statusword: int, velocity: int, mode: int, position: int) -> None:
    t1 = co.encode_tpdo1(node, co.Tpdo1(statusword, velocity, mode))
    t2 = co.encode_tpdo2(node, co.Tpdo2(position))
    assert (t1.arbitration_id, t2.arbitration_id) == (0x180 + node, 0x280 + node)
    assert co.decode_tpdo1(t1.data) == co.Tpdo1(statusword, velocity, mode)
    assert co.decode_tpdo2(t2.data) == co.Tpdo2(position)


@given(st.binary(max_size=8))
def test_pdo_decoders_refuse_wrong_lengths_and_never_raise(data: bytes) -> None:
    assert (co.decode_rpdo1(data) is None) == (len(data) != 7)
    assert (co.decode_tpdo1(data) is None) == (len(data) != 7)
    assert (co.decode_tpdo2(data) is None) == (len(data) != 4)
    co.decode_emcy(1, data)
    co.decode_nmt(data)
    co.decode_heartbeat(data)
    for decode in (CODEC.decode_heartbeat, CODEC.decode_estop, CODEC.decode_reset):
        decode(data)


@given(NODE, U16, st.integers(0, 255), st.binary(min_size=5, max_size=5))
def test_emcy_round_trip(node: int, code: int, register: int, manufacturer: bytes) -> None:
    frame = co.encode_emcy(co.Emcy(node, code, register, manufacturer))
    assert frame.arbitration_id == 0x80 + node
    assert co.decode_emcy(node, frame.data) == co.Emcy(node, code, register, manufacturer)


def test_emcy_descriptions_come_from_canopen() -> None:
    assert co.Emcy(1, 0x8130, 1).description() == "Monitoring"  # canopen's table: 0x81xx communication
    assert co.Emcy(1, 0, 0).is_reset


@given(st.sampled_from(list(co.NmtCommand)), st.integers(0, 127), st.sampled_from(list(co.NmtState)))
def test_nmt_and_heartbeat_round_trip(command: co.NmtCommand, node: int, state: co.NmtState) -> None:
    assert co.decode_nmt(co.encode_nmt(command, node).data) == (command, node)
    hb = co.encode_heartbeat(max(node, 1), state)
    assert hb.arbitration_id == 0x700 + max(node, 1)
    assert co.decode_heartbeat(hb.data) is state
    assert co.decode_heartbeat(bytes([int(state) | 0x80])) is state  # toggle bit ignored


def test_pdo_mapping_equals_the_eds_default_mapping() -> None:
    od = canopen.import_od(str(DEFAULT_EDS), node_id=5)
    bits = {"H": 16, "b": 8, "i": 32}
    for pdo, comm, mapping in ((co.Pdo.RPDO1, 0x1400, 0x1600), (co.Pdo.TPDO1, 0x1800, 0x1A00),
                               (co.Pdo.TPDO2, 0x1801, 0x1A01)):  # fmt: skip
        layout = co.PDO_LAYOUTS[pdo]
        assert od[comm][1].default == co.pdo_cob_id(pdo, 5)
        assert od[mapping][0].default == len(layout)
        for i, (index, sub, code) in enumerate(layout, start=1):
            assert od[mapping][i].default == (index << 16) | (sub << 8) | bits[code]
            obj = od[index]
            assert obj.pdo_mappable
            assert obj.data_type == {"H": 0x6, "b": 0x2, "i": 0x4}[code]


def test_crc8_check_value_and_every_single_bit_error_is_caught() -> None:
    assert crc8_j1850(b"123456789") == 0x4B
    frame = CODEC.encode_heartbeat(
        HeartbeatFields(State.EXECUTING, Cause.NONE, 0.5, frozenset(), False, True, 17)
    )
    for bit in range(len(frame.data) * 8):
        corrupted = bytearray(frame.data)
        corrupted[bit // 8] ^= 1 << (bit % 8)
        decoded = CODEC.decode_heartbeat(bytes(corrupted))
        assert decoded is None or not decoded.crc_ok


FAULTS = st.frozensets(st.sampled_from(list(Fault)))


HEARTBEATS = st.builds(
    HeartbeatFields,
    state=st.sampled_from(list(State)),
    cause=st.sampled_from(list(Cause)),
    speed_scale=st.integers(0, 200).map(lambda k: k / 200),
    faults=FAULTS,
    latched=st.booleans(),
    motion_allowed=st.booleans(),
    counter=st.integers(0, 255),
)


@given(HEARTBEATS)
def test_heartbeat_round_trip(fields: HeartbeatFields) -> None:
    decoded = CODEC.decode_heartbeat(CODEC.encode_heartbeat(fields).data)
    assert decoded is not None and decoded.crc_ok
    assert decoded.fields == fields


@given(st.sampled_from(list(Cause)), st.booleans(), st.integers(0, 255), st.booleans())
def test_estop_and_reset_round_trip(cause: Cause, latched: bool, counter: int, pressed: bool) -> None:
    es = CODEC.decode_estop(CODEC.encode_estop(EStopFields(cause, latched, counter)).data)
    assert es is not None and es.crc_ok and es.fields == EStopFields(cause, latched, counter)
    rr = CODEC.decode_reset(CODEC.encode_reset(ResetFields(pressed, counter)).data)
    assert rr is not None and rr.crc_ok and rr.fields == ResetFields(pressed, counter)


def test_frames_use_the_configured_ids() -> None:
    codec = load_codec(CanConfig(estop_frame_id=0x011, heartbeat_frame_id=0x111, reset_panel_frame_id=0x121))
    assert codec.encode_estop(EStopFields(Cause.STARTUP, True, 0)).arbitration_id == 0x011
    assert codec.encode_reset(ResetFields(True, 0)).arbitration_id == 0x121


def test_dbc_value_tables_match_the_code() -> None:
    db = cantools.database.load_file(str(DEFAULT_DBC))
    for message in ("EStop", "SupervisorHeartbeat"):
        choices = db.get_message_by_name(message).get_signal_by_name("Cause").choices
        assert {int(k): str(v) for k, v in choices.items()} == {c.value: c.name.lower() for c in Cause}
    states = db.get_message_by_name("SupervisorHeartbeat").get_signal_by_name("State").choices
    assert {str(v) for v in states.values()} == {s.value for s in State}
    assert len(FAULT_BITS) <= 8


def test_every_stop_cause_of_the_core_has_a_code() -> None:
    for rule in RULES:
        assert Cause.from_text(rule.name) is not Cause.OTHER, rule.name
    assert Cause.from_text(None) is Cause.NONE
    assert Cause.from_text("cosmic_rays") is Cause.OTHER


def test_describer_names_canopen_objects_and_dbc_signals() -> None:
    describer = FrameDescriber(CODEC, {1: "left"})
    rpdo = co.encode_rpdo1(1, co.Rpdo1(0x0F, 1234))
    assert (
        "0x6040 Controlword=0x000F ENABLE_OPERATION"
        in describer.describe(rpdo.arbitration_id, rpdo.data).text
    )
    assert "0x60FF Target velocity=1234" in describer.describe(rpdo.arbitration_id, rpdo.data).text
    hb = CODEC.encode_heartbeat(HeartbeatFields(State.ESTOP, Cause.STARTUP, 1.0, frozenset(), True, False, 3))
    assert describer.describe(hb.arbitration_id, hb.data).text.startswith(
        "SupervisorHeartbeat state=estop cause=startup"
    )
    assert describer.describe(0x555, b"\x01\x02").text == "0x555 [2] 01 02"


def test_load_codec_errors_for_a_missing_dbc(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        load_codec(CanConfig(), tmp_path / "missing.dbc")
