"""CiA 402 drive profile as data: statusword states, controlword commands, transition tables.

Pure: no I/O, no clock. Two views of the same state machine (CiA 402 / IEC 61800-7-201 §"Drive
state machine", transition numbers in the comments):

* the **master side** (what the supervisor sends): :data:`TRANSITION_CONTROLWORD` maps
  ``(from, to)`` to the controlword that causes it, and :func:`next_state_towards` walks the
  tables to reach a target through the allowed intermediate states;
* the **drive side** (what a drive does, used by ``simulated_drive``): :data:`COMMAND_MASKS`
  decodes a controlword into a :class:`Command`, and :data:`DRIVE_TRANSITIONS` maps
  ``(state, command)`` to the next state.

The tests check the tables against each other and against ``canopen.profiles.p402``.
"""

from __future__ import annotations

from enum import IntEnum, StrEnum


class DriveState(StrEnum):
    """Power states of a CiA 402 drive, decoded from the statusword (0x6041)."""

    NOT_READY_TO_SWITCH_ON = "not_ready_to_switch_on"
    SWITCH_ON_DISABLED = "switch_on_disabled"
    READY_TO_SWITCH_ON = "ready_to_switch_on"
    SWITCHED_ON = "switched_on"
    OPERATION_ENABLED = "operation_enabled"
    QUICK_STOP_ACTIVE = "quick_stop_active"
    FAULT_REACTION_ACTIVE = "fault_reaction_active"
    FAULT = "fault"


#: statusword (mask, value) per state; bits 0-3, 5, 6 (ready, switched on, op enabled, fault,
#: quick stop, switch on disabled).
STATUSWORD_MASKS: dict[DriveState, tuple[int, int]] = {
    DriveState.NOT_READY_TO_SWITCH_ON: (0x4F, 0x00),
    DriveState.SWITCH_ON_DISABLED: (0x4F, 0x40),
    DriveState.READY_TO_SWITCH_ON: (0x6F, 0x21),
    DriveState.SWITCHED_ON: (0x6F, 0x23),
    DriveState.OPERATION_ENABLED: (0x6F, 0x27),
    DriveState.QUICK_STOP_ACTIVE: (0x6F, 0x07),
    DriveState.FAULT_REACTION_ACTIVE: (0x4F, 0x0F),
    DriveState.FAULT: (0x4F, 0x08),
}

SW_VOLTAGE_ENABLED = 0x0010
SW_REMOTE = 0x0200
SW_TARGET_REACHED = 0x0400


class Controlword(IntEnum):
    """Controlword (0x6040) values the supervisor sends (bit 7 fault reset acts on its rising edge)."""

    DISABLE_VOLTAGE = 0x0000
    QUICK_STOP = 0x0002
    SHUTDOWN = 0x0006
    SWITCH_ON = 0x0007  # also "disable operation" from operation enabled (transition 5)
    ENABLE_OPERATION = 0x000F
    FAULT_RESET = 0x0080


class Command(StrEnum):
    """Device-control commands a drive decodes from its controlword."""

    SHUTDOWN = "shutdown"
    SWITCH_ON = "switch_on"  # "disable operation" when coming from operation enabled
    ENABLE_OPERATION = "enable_operation"
    DISABLE_VOLTAGE = "disable_voltage"
    QUICK_STOP = "quick_stop"
    FAULT_RESET = "fault_reset"


#: controlword (mask, value) per command, bits 0-3 and 7 (CiA 402 table "device control commands").
#: Checked in this order: fault reset and disable voltage dominate the others.
COMMAND_MASKS: dict[Command, tuple[int, int]] = {
    Command.FAULT_RESET: (0x80, 0x80),
    Command.DISABLE_VOLTAGE: (0x82, 0x00),
    Command.QUICK_STOP: (0x86, 0x02),
    Command.SHUTDOWN: (0x87, 0x06),
    Command.SWITCH_ON: (0x8F, 0x07),
    Command.ENABLE_OPERATION: (0x8F, 0x0F),
}

_S = DriveState

#: master side: the controlword that moves a drive from one state to the next.
TRANSITION_CONTROLWORD: dict[tuple[DriveState, DriveState], Controlword] = {
    (_S.SWITCH_ON_DISABLED, _S.READY_TO_SWITCH_ON): Controlword.SHUTDOWN,  # transition 2
    (_S.READY_TO_SWITCH_ON, _S.SWITCHED_ON): Controlword.SWITCH_ON,  # transition 3
    (_S.SWITCHED_ON, _S.OPERATION_ENABLED): Controlword.ENABLE_OPERATION,  # transition 4
    (_S.OPERATION_ENABLED, _S.SWITCHED_ON): Controlword.SWITCH_ON,  # transition 5
    (_S.SWITCHED_ON, _S.READY_TO_SWITCH_ON): Controlword.SHUTDOWN,  # transition 6
    (_S.READY_TO_SWITCH_ON, _S.SWITCH_ON_DISABLED): Controlword.DISABLE_VOLTAGE,  # transition 7
    (_S.OPERATION_ENABLED, _S.READY_TO_SWITCH_ON): Controlword.SHUTDOWN,  # transition 8
    (_S.OPERATION_ENABLED, _S.SWITCH_ON_DISABLED): Controlword.DISABLE_VOLTAGE,  # transition 9
    (_S.SWITCHED_ON, _S.SWITCH_ON_DISABLED): Controlword.DISABLE_VOLTAGE,  # transition 10
    (_S.OPERATION_ENABLED, _S.QUICK_STOP_ACTIVE): Controlword.QUICK_STOP,  # transition 11
    (_S.QUICK_STOP_ACTIVE, _S.SWITCH_ON_DISABLED): Controlword.DISABLE_VOLTAGE,  # transition 12
    (_S.FAULT, _S.SWITCH_ON_DISABLED): Controlword.FAULT_RESET,  # transition 15
}

#: drive side: the next state for a decoded command (absent pair: the command is ignored).
DRIVE_TRANSITIONS: dict[tuple[DriveState, Command], DriveState] = {
    (_S.SWITCH_ON_DISABLED, Command.SHUTDOWN): _S.READY_TO_SWITCH_ON,  # 2
    (_S.READY_TO_SWITCH_ON, Command.SWITCH_ON): _S.SWITCHED_ON,  # 3
    (_S.READY_TO_SWITCH_ON, Command.ENABLE_OPERATION): _S.SWITCHED_ON,  # 3 (then 4 next cycle)
    (_S.SWITCHED_ON, Command.ENABLE_OPERATION): _S.OPERATION_ENABLED,  # 4
    (_S.OPERATION_ENABLED, Command.SWITCH_ON): _S.SWITCHED_ON,  # 5
    (_S.SWITCHED_ON, Command.SHUTDOWN): _S.READY_TO_SWITCH_ON,  # 6
    (_S.READY_TO_SWITCH_ON, Command.DISABLE_VOLTAGE): _S.SWITCH_ON_DISABLED,  # 7
    (_S.READY_TO_SWITCH_ON, Command.QUICK_STOP): _S.SWITCH_ON_DISABLED,  # 7
    (_S.OPERATION_ENABLED, Command.SHUTDOWN): _S.READY_TO_SWITCH_ON,  # 8
    (_S.OPERATION_ENABLED, Command.DISABLE_VOLTAGE): _S.SWITCH_ON_DISABLED,  # 9
    (_S.SWITCHED_ON, Command.DISABLE_VOLTAGE): _S.SWITCH_ON_DISABLED,  # 10
    (_S.SWITCHED_ON, Command.QUICK_STOP): _S.SWITCH_ON_DISABLED,  # 10
    (_S.OPERATION_ENABLED, Command.QUICK_STOP): _S.QUICK_STOP_ACTIVE,  # 11
    (_S.QUICK_STOP_ACTIVE, Command.DISABLE_VOLTAGE): _S.SWITCH_ON_DISABLED,  # 12
    (_S.FAULT, Command.FAULT_RESET): _S.SWITCH_ON_DISABLED,  # 15 (rising edge of bit 7)
}

#: master side paths: from each state, the next state on the way to "operation enabled"
#: (quick stop active goes round through switch on disabled; transition 16 is not used) ...
_POWER_UP_NEXT: dict[DriveState, DriveState] = {
    _S.SWITCH_ON_DISABLED: _S.READY_TO_SWITCH_ON,
    _S.READY_TO_SWITCH_ON: _S.SWITCHED_ON,
    _S.SWITCHED_ON: _S.OPERATION_ENABLED,
    _S.QUICK_STOP_ACTIVE: _S.SWITCH_ON_DISABLED,
    _S.FAULT: _S.SWITCH_ON_DISABLED,
}
#: ... and on the way to "switch on disabled": a moving drive is quick-stopped first.
_POWER_DOWN_NEXT: dict[DriveState, DriveState] = {
    _S.OPERATION_ENABLED: _S.QUICK_STOP_ACTIVE,
    _S.QUICK_STOP_ACTIVE: _S.SWITCH_ON_DISABLED,
    _S.SWITCHED_ON: _S.SWITCH_ON_DISABLED,
    _S.READY_TO_SWITCH_ON: _S.SWITCH_ON_DISABLED,
    _S.FAULT: _S.SWITCH_ON_DISABLED,
}


def decode_statusword(statusword: int) -> DriveState | None:
    """The drive state a statusword reports, or ``None`` for a pattern CiA 402 does not define."""
    for state, (mask, value) in STATUSWORD_MASKS.items():
        if statusword & mask == value:
            return state
    return None


def encode_statusword(state: DriveState, extra_bits: int = 0) -> int:
    """A statusword reporting ``state`` (drive side); ``extra_bits`` outside the state mask are ORed in."""
    mask, value = STATUSWORD_MASKS[state]
    return value | (extra_bits & ~mask & 0xFFFF)


def decode_controlword(controlword: int) -> Command | None:
    """The device-control command in a controlword (drive side; fault reset wants a rising edge)."""
    for command, (mask, value) in COMMAND_MASKS.items():
        if controlword & mask == value:
            return command
    return None


def next_state_towards(current: DriveState, target: DriveState) -> DriveState | None:
    """The next state on the way from ``current`` to ``target``.

    Only ``OPERATION_ENABLED`` and ``SWITCH_ON_DISABLED`` are targets the supervisor uses.
    Returns ``None`` when already there or when no commanded transition leaves ``current``
    (not ready to switch on, fault reaction active: the drive moves on by itself).

    Raises:
        ValueError: ``target`` is not one of the two supported targets.
    """
    if current == target:
        return None
    if target == _S.OPERATION_ENABLED:
        return _POWER_UP_NEXT.get(current)
    if target == _S.SWITCH_ON_DISABLED:
        return _POWER_DOWN_NEXT.get(current)
    raise ValueError(f"unsupported target state {target}")


def controlword_towards(current: DriveState, target: DriveState) -> Controlword | None:
    """The controlword for the next step from ``current`` towards ``target`` (``None``: nothing to send)."""
    step = next_state_towards(current, target)
    if step is None:
        return None
    return TRANSITION_CONTROLWORD[(current, step)]
