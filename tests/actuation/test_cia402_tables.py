"""The CiA 402 tables checked as tables (canopen's test_p402 style) and against canopen's own."""

from __future__ import annotations

import pytest
from canopen.profiles.p402 import State402
from hypothesis import given
from hypothesis import strategies as st

from supervisor.actuation.cia402 import (
    COMMAND_MASKS,
    DRIVE_TRANSITIONS,
    STATUSWORD_MASKS,
    TRANSITION_CONTROLWORD,
    Command,
    Controlword,
    DriveState,
    controlword_towards,
    decode_controlword,
    decode_statusword,
    encode_statusword,
    next_state_towards,
)

CANOPEN_NAMES = {state: state.value.upper().replace("_", " ") for state in DriveState}


def test_every_state_has_a_unique_mask_value_pair() -> None:
    assert set(STATUSWORD_MASKS) == set(DriveState)
    assert len(set(STATUSWORD_MASKS.values())) == len(STATUSWORD_MASKS)


def test_statusword_patterns_never_overlap() -> None:
    for statusword in range(0x10000):
        matches = [s for s, (mask, value) in STATUSWORD_MASKS.items() if statusword & mask == value]
        assert len(matches) <= 1, hex(statusword)


@given(st.sampled_from(list(DriveState)), st.integers(0, 0xFFFF))
def test_statusword_round_trip_with_any_other_bits(state: DriveState, extra: int) -> None:
    assert decode_statusword(encode_statusword(state, extra)) is state


def test_every_controlword_byte_is_exactly_one_command() -> None:
    for controlword in range(0x100):
        matches = [c for c, (mask, value) in COMMAND_MASKS.items() if controlword & mask == value]
        if controlword & 0x80:
            assert Command.FAULT_RESET in matches  # bit 7 dominates
        else:
            assert len(matches) == 1, hex(controlword)
        assert decode_controlword(controlword) is matches[0]


@pytest.mark.parametrize(
    ("controlword", "command"),
    [
        (Controlword.DISABLE_VOLTAGE, Command.DISABLE_VOLTAGE),
        (Controlword.QUICK_STOP, Command.QUICK_STOP),
        (Controlword.SHUTDOWN, Command.SHUTDOWN),
        (Controlword.SWITCH_ON, Command.SWITCH_ON),
        (Controlword.ENABLE_OPERATION, Command.ENABLE_OPERATION),
        (Controlword.FAULT_RESET, Command.FAULT_RESET),
    ],
)
def test_each_controlword_decodes_to_its_command(controlword: Controlword, command: Command) -> None:
    assert decode_controlword(int(controlword)) is command


def test_master_table_and_drive_table_agree() -> None:
    for (source, target), controlword in TRANSITION_CONTROLWORD.items():
        command = decode_controlword(int(controlword))
        assert command is not None
        assert DRIVE_TRANSITIONS[(source, command)] is target, (source, target)


def test_every_drive_transition_leaves_a_known_state_for_a_known_state() -> None:
    for (source, command), target in DRIVE_TRANSITIONS.items():
        assert source in DriveState and target in DriveState and command in Command
        assert source is not target


@pytest.mark.parametrize("target", [DriveState.OPERATION_ENABLED, DriveState.SWITCH_ON_DISABLED])
@pytest.mark.parametrize("start", list(DriveState))
def test_walking_the_tables_reaches_the_target(start: DriveState, target: DriveState) -> None:
    state, steps = start, 0
    while (nxt := next_state_towards(state, target)) is not None:
        cw = controlword_towards(state, target)
        assert cw is not None
        command = decode_controlword(int(cw))
        assert command is not None
        assert DRIVE_TRANSITIONS[(state, command)] is nxt  # the drive really goes there
        state, steps = nxt, steps + 1
        assert steps <= 4
    if start in (DriveState.NOT_READY_TO_SWITCH_ON, DriveState.FAULT_REACTION_ACTIVE):
        assert state is start  # the drive leaves these by itself; nothing to command
    else:
        assert state is target


def test_power_down_from_operation_enabled_goes_through_quick_stop() -> None:
    assert (
        controlword_towards(DriveState.OPERATION_ENABLED, DriveState.SWITCH_ON_DISABLED)
        is Controlword.QUICK_STOP
    )
    assert (
        controlword_towards(DriveState.QUICK_STOP_ACTIVE, DriveState.SWITCH_ON_DISABLED)
        is Controlword.DISABLE_VOLTAGE
    )


def test_unsupported_target_raises() -> None:
    with pytest.raises(ValueError, match="unsupported target"):
        next_state_towards(DriveState.SWITCHED_ON, DriveState.READY_TO_SWITCH_ON)


def test_statusword_masks_equal_canopens() -> None:
    assert {CANOPEN_NAMES[s]: mv for s, mv in STATUSWORD_MASKS.items()} == State402.SW_MASK


def test_transition_controlwords_equal_canopens() -> None:
    for (source, target), controlword in TRANSITION_CONTROLWORD.items():
        assert State402.TRANSITIONTABLE[(CANOPEN_NAMES[source], CANOPEN_NAMES[target])] == int(controlword)
