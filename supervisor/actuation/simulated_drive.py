"""A simulated CiA 402 wheel drive built on canopen's ``LocalNode`` (product code: ``demo``,
``run --simulated-drives`` and ``bench`` drive it in-process; ``hil.drive_sim`` runs it as a process).

:class:`DriveSim` is one drive as a class that the caller steps with its own clock;
:mod:`supervisor.actuation.simulated_drives` builds the two in-process drives of a config.

The drive is its object dictionary: a ``canopen.LocalNode`` from the EDS (default
``config/cia402_drive.eds``). canopen's SDO server answers the master (in-process: in canopen's
notifier thread on a bus of its own, so a master configures the drive before anyone steps it; as
a process: inside the firmware cycle). The PDO mapping, heartbeat times, dead-man and ramps are
whatever the dictionary holds, i.e. whatever the master wrote: nothing here shares a codec with
the supervisor. Like a real device it refuses (SDO abort) a mapping change while the PDO is
valid, an object that cannot be mapped and a PDO longer than 8 bytes.

Each :meth:`DriveSim.step` is one firmware cycle:

* NMT: boot-up message, then pre-operational (``full``) or straight to operational (``adi-agv``,
  as that firmware does); obeys NMT start/stop/pre-op/reset. RPDOs are processed only when
  operational. Heartbeat (0x700+n) at the producer heartbeat time 0x1017.
* RPDOs decoded by the mapping in 0x1600ff, TPDOs built from 0x1A00ff, sent when their content
  changes and at least every event timer (0x1800ff:05).
* Power state machine driven by the controlword (tables in :mod:`supervisor.actuation.cia402`);
  fault reset on the rising edge of bit 7; the halt bit (8) ramps to zero.
* In *operation enabled* with mode 3 the velocity follows 0x60FF (capped by 0x607F), speeding up
  with 0x6083 and slowing down with 0x6084; *quick stop active* and *fault reaction active* ramp
  to zero with 0x6085 (with 0x6084 where the dictionary has no 0x6085, as the ADI firmware does).
  After a quick stop the drive stays in *quick stop active* (0x605A 5-8) or goes to *switch on
  disabled* by itself (0x605A 1-4, and always with ``adi-agv``).
* Dead-man (``full`` only; the ``adi-agv`` firmware has none): the consumer heartbeat 0x1016
  (armed by the first heartbeat of the watched node) and the RPDO event timer 0x1400:05 (armed
  by the first RPDO). A miss sends EMCY 0x8130 (heartbeat) / 0x8250 (RPDO timeout) and acts as
  0x6007 says: 1 fault, 2 disable voltage, 3 quick stop.

Power: :meth:`DriveSim.power_off` cuts the supply (silent, SDO unanswered, motor stopped, the
dictionary back to the EDS defaults); :meth:`DriveSim.power_on` boots it again (boot-up message,
then NMT as above), as after a power cycle or a brown-out. ``DriveSimOptions.power_on_after``
keeps a drive unpowered for that long after its first step (a drive switched on late).

Fault injection: ``fail_after`` (drive fault, EMCY 0x4210), ``no_heartbeat_after``,
``silent_after`` (send nothing at all), ``drop_objects`` (not in the dictionary: SDO abort
0x06020000), ``abort_writes`` (SDO writes of an index are aborted with a code); at run time
:meth:`DriveSim.raise_fault` and the ``inject`` flags.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import can
import canopen
from canopen.objectdictionary import ODVariable
from canopen.sdo.exceptions import SdoAbortedError

from supervisor.actuation import canopen_frames as co
from supervisor.actuation.cia402 import (
    DRIVE_TRANSITIONS,
    SW_REMOTE,
    SW_TARGET_REACHED,
    SW_VOLTAGE_ENABLED,
    Command,
    DriveState,
    decode_controlword,
    encode_statusword,
)
from supervisor.actuation.eds import PROJECT_EDS

EMCY_HEARTBEAT_ERROR = 0x8130  # "life guard error or heartbeat error"
EMCY_RPDO_TIMEOUT = 0x8250  # "RPDO timeout"
EMCY_INJECTED_FAULT = 0x4210  # "excess temperature device"
ERROR_REGISTER_GENERIC = 0x01
ABORT_UNSUPPORTED_ACCESS = 0x06010000
ABORT_NOT_MAPPABLE = 0x06040041
ABORT_PDO_TOO_LONG = 0x06040042
HALT_BIT = 0x0100
_PDO_INVALID = 0x8000_0000
_INT32 = 1 << 32


def wrap_int32(value: float) -> int:
    return ((math.floor(value) + (1 << 31)) % _INT32) - (1 << 31)


class Profile(StrEnum):
    """Behaviour profiles (see the module docstring)."""

    FULL = "full"  # consumer heartbeat, RPDO deadline, 0x6007, 0x605A, ramps 0x6083/0x6084/0x6085
    ADI_AGV = "adi-agv"  # Analog Devices AGV motor controller firmware: no dead-man, quick stop ends disabled


@dataclass
class DriveSimOptions:
    """Behaviour of one simulated drive (times in seconds, ramps in counts/s²)."""

    node_id: int
    profile: Profile = Profile.FULL
    eds: Path | None = None  # None: config/cia402_drive.eds
    acceleration: float = 100_000.0  # when the dictionary has no (or a zero) 0x6083 / 0x6084
    quick_stop_deceleration: float = 250_000.0  # when it has no 0x6085 and no 0x6084
    fail_after: float | None = None
    no_heartbeat_after: float | None = None
    silent_after: float | None = None
    drop_objects: tuple[int, ...] = ()
    abort_writes: dict[int, int] = field(default_factory=dict)
    power_on_after: float | None = None  # None: powered from the first step

    def eds_path(self) -> Path:
        return self.eds if self.eds is not None else PROJECT_EDS


@dataclass
class _Injection:
    fault: bool = False
    heartbeat_off: bool = False
    silent: bool = False
    applied_fault: bool = field(default=False, repr=False)


@dataclass(frozen=True)
class _Pdo:
    cob_id: int
    entries: tuple[tuple[int, int, int], ...]  # (index, subindex, bytes)
    event_timer_s: float


class DriveSim:
    """One simulated drive. Call :meth:`step` with a monotonic ``now`` at a steady rate.

    ``sdo_bus``: a bus on which canopen's notifier thread answers SDO at any time (in-process
    use); without it, SDO requests are answered inside :meth:`step`.
    """

    def __init__(
        self,
        bus: can.BusABC,
        options: DriveSimOptions,
        *,
        sdo_bus: can.BusABC | None = None,
        on_event: Callable[[dict[str, object]], None] | None = None,
    ) -> None:
        self.bus = bus
        self.options = options
        self.node_id = options.node_id
        self._on_event = on_event or (lambda _event: None)
        od = canopen.import_od(str(options.eds_path()), options.node_id)
        for index in options.drop_objects:
            if index in od:
                del od[index]
        self.node = canopen.LocalNode(options.node_id, od)
        # the firmware cycle sends the heartbeat (and its injections), not canopen's timer thread
        self.node._write_callbacks[:] = [self._on_sdo_write]  # replaces canopen's NmtSlave.on_write
        self._network = canopen.Network(sdo_bus if sdo_bus is not None else bus)
        self._network.subscribe(self.node.sdo.rx_cobid, self._on_sdo_request)
        self.node.sdo.network = self._network
        self._sdo_in_step = sdo_bus is None
        if sdo_bus is not None:
            self._network.NOTIFIER_CYCLE = 0.1  # close() waits at most this for the thread
            self._network.connect()  # canopen's notifier thread on the SDO bus only
        self._pdo_dirty = True
        self._rpdos: list[_Pdo] = []
        self._tpdos: list[_Pdo] = []
        self._tpdo_sent: dict[int, tuple[float, bytes]] = {}
        self.nmt_state = co.NmtState.BOOT_UP
        self.powered = options.power_on_after is None  # switched on late: off until then
        self._boot_pending = True  # the boot-up message goes out in the next powered step
        self._power_on_t: float | None = None
        self.state = DriveState.SWITCH_ON_DISABLED
        self.velocity = 0.0
        self.position = 0.0
        self.inject = _Injection()
        self._previous_cw = 0
        self._start_t: float | None = None
        self._last_step_t: float | None = None
        self._last_heartbeat_t = float("-inf")
        self._rpdo_t: float | None = None  # None: RPDO deadline not armed yet
        self._consumed: dict[int, float] = {}  # watched node -> last heartbeat
        self._stop_then_fault: int | None = None  # EMCY code to raise once the stop ends
        self.emcy_sent: list[int] = []
        if options.power_on_after is None:
            self._boot()  # powered from the start: the boot-up message comes before any SDO answer

    # --- the object dictionary ------------------------------------------------------------
    def has(self, index: int, subindex: int = 0) -> bool:
        od = self.node.object_dictionary
        if index not in od:
            return False
        obj = od[index]
        return subindex == 0 if isinstance(obj, ODVariable) else subindex in obj.subindices

    def _var(self, index: int, subindex: int) -> ODVariable:
        obj = self.node.object_dictionary[index]
        return obj if isinstance(obj, ODVariable) else obj[subindex]

    def get(self, index: int, subindex: int = 0, default: int = 0) -> int:
        """An integer object's current value (``default`` when the dictionary lacks it)."""
        if not self.has(index, subindex):
            return default
        value = self._var(index, subindex).decode_raw(self.node.get_data(index, subindex))
        return value if isinstance(value, int) else default

    def _put(self, index: int, subindex: int, value: int) -> None:
        """The firmware updates one of its own objects (no SDO write callbacks)."""
        if self.has(index, subindex):
            raw = self._var(index, subindex).encode_raw(value)
            self.node.data_store.setdefault(index, {})[subindex] = raw

    def _on_sdo_write(self, index: int, subindex: int, od: ODVariable, data: bytes, **_kw: Any) -> None:
        """Checks of a master's SDO write, as a device makes them (raising aborts the transfer)."""
        if index in self.options.abort_writes:
            raise SdoAbortedError(self.options.abort_writes[index])
        if 0x1600 <= index <= 0x17FF or 0x1A00 <= index <= 0x1BFF:
            if not self.get(index - 0x200, 1) & _PDO_INVALID:
                raise SdoAbortedError(ABORT_UNSUPPORTED_ACCESS)  # change a mapping only while disabled
            value = int.from_bytes(data, "little")
            if subindex > 0 and value:
                target, target_sub, bits = value >> 16, (value >> 8) & 0xFF, value & 0xFF
                if (
                    not self.has(target, target_sub)
                    or not self._var(target, target_sub).pdo_mappable
                    or len(self._var(target, target_sub)) != bits
                ):
                    raise SdoAbortedError(ABORT_NOT_MAPPABLE)
            if subindex == 0:
                total = sum(self.get(index, s) & 0xFF for s in range(1, value + 1))
                if total > 64:
                    raise SdoAbortedError(ABORT_PDO_TOO_LONG)
        self._pdo_dirty = True

    def _read_pdos(self, comm_base: int) -> list[_Pdo]:
        out = []
        for comm in range(comm_base, comm_base + 0x200):
            if not self.has(comm, 1):
                if comm > comm_base + 8:
                    break
                continue
            cob = self.get(comm, 1)
            if cob & _PDO_INVALID:
                continue
            mapping = comm + 0x200
            entries = []
            for sub in range(1, self.get(mapping, 0) + 1):
                value = self.get(mapping, sub)
                entries.append((value >> 16, (value >> 8) & 0xFF, (value & 0xFF) // 8))
            out.append(_Pdo(cob & 0x7FF, tuple(entries), self.get(comm, 5) / 1000.0))
        return out

    def _refresh_pdos(self) -> None:
        if self._pdo_dirty:
            self._pdo_dirty = False
            self._rpdos = self._read_pdos(0x1400)
            self._tpdos = self._read_pdos(0x1800)

    # --- public ---------------------------------------------------------------------------
    def step(self, now: float) -> None:
        """Receive, update the drive, send: one cycle of the drive's firmware (never blocks)."""
        if self._start_t is None:
            self._start_t = now
            self._last_step_t = now
            if self.options.power_on_after is not None:
                self._power_on_t = now + self.options.power_on_after
        if self._power_on_t is not None and now >= self._power_on_t:
            self._power_on_t = None
            self.power_on()
        if not self.powered:
            self._last_step_t = now
            self._drain()
            return
        if self._boot_pending:
            self._boot()
        self._apply_schedule(now)
        self._refresh_pdos()
        self._receive(now)
        self._refresh_pdos()
        self._dead_man(now)
        dt = max(0.0, now - (self._last_step_t if self._last_step_t is not None else now))
        self._last_step_t = now
        self._move(dt)
        self._publish()
        self._transmit(now)

    def power_off(self) -> None:
        """Cut the supply: silent, SDO unanswered, motor stopped, the dictionary lost (RAM)."""
        self._event("power", on=False)
        self.powered = False
        self._forget_configuration("power off")
        self.nmt_state = co.NmtState.BOOT_UP

    def power_on(self) -> None:
        """Supply back: it boots (boot-up message, then NMT as the profile does)."""
        if not self.powered:
            self._event("power", on=True)
            self.powered = True
            self._boot()

    def power_cycle(self) -> None:
        """Off and at once on again (a brown-out, a drive's own reset)."""
        self.power_off()
        self.power_on()

    def raise_fault(self) -> None:
        """Run-time injection: the drive faults (fault reaction, then fault, EMCY 0x4210)."""
        self.inject.fault = True

    def statusword(self) -> int:
        extra = SW_REMOTE
        if self.state in (
            DriveState.READY_TO_SWITCH_ON,
            DriveState.SWITCHED_ON,
            DriveState.OPERATION_ENABLED,
        ):
            extra |= SW_VOLTAGE_ENABLED
        if self.state == DriveState.OPERATION_ENABLED and abs(self.velocity - self._target()) < 1.0:
            extra |= SW_TARGET_REACHED
        return encode_statusword(self.state, extra)

    def close(self) -> None:
        """Stop canopen's notifier (if any) and shut the buses down."""
        if not self._sdo_in_step:
            self._network.disconnect()  # shuts the SDO bus down
        self.bus.shutdown()

    # --- internals ------------------------------------------------------------------------
    def _event(self, kind: str, **data: object) -> None:
        self._on_event({"event": kind, "node": self.node_id, **data})

    def _elapsed(self, now: float) -> float:
        return now - (self._start_t if self._start_t is not None else now)

    def _apply_schedule(self, now: float) -> None:
        o, elapsed = self.options, self._elapsed(now)
        if o.fail_after is not None and elapsed >= o.fail_after and not self.inject.applied_fault:
            self.inject.fault = True
        if (
            o.no_heartbeat_after is not None
            and elapsed >= o.no_heartbeat_after
            and not self.inject.heartbeat_off
        ):
            self.inject.heartbeat_off = True
            self._event("injected", what="heartbeat_off")
        if o.silent_after is not None and elapsed >= o.silent_after and not self.inject.silent:
            self.inject.silent = True
            self._event("injected", what="silent")
        if self.inject.fault and not self.inject.applied_fault:
            self.inject.applied_fault = True
            self._event("injected", what="fault")
            self._enter_fault(EMCY_INJECTED_FAULT, "injected")

    def _set_state(self, state: DriveState, why: str) -> None:
        if state != self.state:
            self._event("state", previous=self.state.value, state=state.value, why=why)
            self.state = state

    def _set_nmt(self, state: co.NmtState) -> None:
        if state != self.nmt_state:
            self._event("nmt", state=state.name)
            self.nmt_state = state

    def _enter_fault(self, emcy_code: int, why: str) -> None:
        if self.state == DriveState.OPERATION_ENABLED or (
            self.state == DriveState.QUICK_STOP_ACTIVE and abs(self.velocity) > 0
        ):
            self._set_state(DriveState.FAULT_REACTION_ACTIVE, why)
            self._stop_then_fault = emcy_code
            return
        self._set_state(DriveState.FAULT, why)
        self._emcy(emcy_code)

    def _emcy(self, code: int) -> None:
        self.emcy_sent.append(code)
        self._event("fault" if code else "fault_reset", emcy=f"0x{code:04X}")
        register = ERROR_REGISTER_GENERIC if code else 0
        self._send(co.encode_emcy(co.Emcy(self.node_id, code, register)))

    def _receive(self, now: float) -> None:
        rpdos = {pdo.cob_id: pdo for pdo in self._rpdos}
        sdo_rx = self.node.sdo.rx_cobid
        while True:
            try:
                msg = self.bus.recv(timeout=0.0)
            except (can.CanError, OSError):
                return
            if msg is None:
                return
            if msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame:
                continue
            cob_id, data = msg.arbitration_id, bytes(msg.data)
            if cob_id == co.NMT_COB_ID:
                self._on_nmt(data)
            elif cob_id == sdo_rx and self._sdo_in_step:
                self.node.sdo.on_request(cob_id, data, msg.timestamp)  # type: ignore[no-untyped-call]
                rpdos = {pdo.cob_id: pdo for pdo in self._read_pdos(0x1400)} if self._pdo_dirty else rpdos
            elif cob_id in rpdos:
                self._on_rpdo(rpdos[cob_id], data, now)
            elif cob_id & 0x780 == co.HEARTBEAT_COB_BASE and len(data) == 1:
                self._consumed[cob_id & 0x7F] = now

    def _on_nmt(self, data: bytes) -> None:
        decoded = co.decode_nmt(data)
        if decoded is None or decoded[1] not in (0, self.node_id):
            return
        command = decoded[0]
        if command == co.NmtCommand.START:
            self._set_nmt(co.NmtState.OPERATIONAL)
        elif command == co.NmtCommand.STOP:
            self._set_nmt(co.NmtState.STOPPED)
        elif command == co.NmtCommand.ENTER_PRE_OPERATIONAL:
            self._set_nmt(co.NmtState.PRE_OPERATIONAL)
        else:  # reset node / communication: boot again, unpowered, dictionary from the EDS
            self._forget_configuration("nmt reset")
            self.nmt_state = co.NmtState.BOOT_UP
            self._boot_pending = True

    def _boot(self) -> None:
        self._boot_pending = False
        self.nmt_state = co.NmtState.BOOT_UP
        self._send(co.encode_heartbeat(self.node_id, co.NmtState.BOOT_UP))
        adi = self.options.profile == Profile.ADI_AGV  # that firmware starts straight into operational
        self._set_nmt(co.NmtState.OPERATIONAL if adi else co.NmtState.PRE_OPERATIONAL)

    def _forget_configuration(self, why: str) -> None:
        """Back to the state after power-on: unpowered motor, the dictionary from the EDS."""
        self._set_state(DriveState.SWITCH_ON_DISABLED, why)
        self.velocity = 0.0
        self._previous_cw = 0
        self._stop_then_fault = None
        self._rpdo_t = None
        self._consumed.clear()
        self._tpdo_sent.clear()
        self._last_heartbeat_t = float("-inf")
        self.node.data_store.clear()
        self._pdo_dirty = True

    def _on_sdo_request(self, cob_id: int, data: bytearray, timestamp: float) -> None:
        if self.powered:  # an unpowered drive answers nothing
            self.node.sdo.on_request(cob_id, data, timestamp)  # type: ignore[no-untyped-call]

    def _drain(self) -> None:
        """Unpowered: frames on the bus reach nobody."""
        with contextlib.suppress(can.CanError, OSError):
            while self.bus.recv(timeout=0.0) is not None:
                pass

    def _on_rpdo(self, pdo: _Pdo, data: bytes, now: float) -> None:
        if self.nmt_state != co.NmtState.OPERATIONAL:
            return
        if len(data) < sum(size for _, _, size in pdo.entries):
            return  # CiA 301: a short PDO is not processed
        offset = 0
        for index, subindex, size in pdo.entries:
            self._put_raw(index, subindex, data[offset : offset + size])
            offset += size
        self._rpdo_t = now
        controlword = self.get(0x6040)
        previous, self._previous_cw = self._previous_cw, controlword
        command = decode_controlword(controlword)
        if command == Command.FAULT_RESET and previous & 0x80:
            return  # fault reset acts on the rising edge only
        if command is None or self.state == DriveState.FAULT_REACTION_ACTIVE:
            return
        nxt = DRIVE_TRANSITIONS.get((self.state, command))
        if nxt is None:
            return
        if self.state == DriveState.FAULT and nxt == DriveState.SWITCH_ON_DISABLED:
            self._stop_then_fault = None
            self._emcy(0x0000)  # error reset
        self._set_state(nxt, command.value)

    def _put_raw(self, index: int, subindex: int, raw: bytes) -> None:
        if self.has(index, subindex):
            self.node.data_store.setdefault(index, {})[subindex] = bytes(raw)

    def _dead_man(self, now: float) -> None:
        if self.options.profile != Profile.FULL:
            return  # the ADI firmware has no consumer heartbeat and no RPDO timeout monitoring
        for sub in range(1, self.get(0x1016, 0) + 1):
            entry = self.get(0x1016, sub)
            watched, limit_ms = (entry >> 16) & 0x7F, entry & 0xFFFF
            seen = self._consumed.get(watched)
            if limit_ms and seen is not None and now - seen > limit_ms / 1000.0:
                del self._consumed[watched]  # re-armed by its next heartbeat
                self._lost_connection(EMCY_HEARTBEAT_ERROR, f"no heartbeat of node {watched}")
        deadline_ms = self.get(0x1400, 5)
        if deadline_ms and self._rpdo_t is not None and now - self._rpdo_t > deadline_ms / 1000.0:
            self._rpdo_t = None  # re-armed by the next RPDO
            self._lost_connection(EMCY_RPDO_TIMEOUT, "no RPDO")

    def _lost_connection(self, emcy_code: int, what: str) -> None:
        option = self.get(0x6007, 0, default=0)
        self._event("watchdog", missing=what, action=option)
        if option == 1:
            self._enter_fault(emcy_code, f"dead-man: {what}")
            return
        self._emcy(emcy_code)
        if option == 2 and self.state != DriveState.FAULT:
            self._set_state(DriveState.SWITCH_ON_DISABLED, f"dead-man: {what}")
        elif option == 3 and self.state == DriveState.OPERATION_ENABLED:
            self._set_state(DriveState.QUICK_STOP_ACTIVE, f"dead-man: {what}")

    def _target(self) -> float:
        if self.get(0x6060) != co.PROFILE_VELOCITY_MODE or self.get(0x6040) & HALT_BIT:
            return 0.0
        limit = self.get(0x607F, default=0)
        target = float(self.get(0x60FF))
        return max(-limit, min(limit, target)) if limit > 0 else target

    def _ramp(self, index: int, fallback: float) -> float:
        value = self.get(index, default=0)
        return float(value) if value > 0 else fallback

    def _move(self, dt: float) -> None:
        o = self.options
        if self.state == DriveState.OPERATION_ENABLED:
            target = self._target()
            slowing = abs(target) < abs(self.velocity) or target * self.velocity < 0
            rate = self._ramp(0x6084, o.acceleration) if slowing else self._ramp(0x6083, o.acceleration)
            limit = rate * dt
        elif self.state in (DriveState.QUICK_STOP_ACTIVE, DriveState.FAULT_REACTION_ACTIVE):
            target = 0.0
            limit = self._ramp(0x6085, self._ramp(0x6084, o.quick_stop_deceleration)) * dt
        else:
            target, limit = 0.0, math.inf  # unpowered: no torque (the sim does not coast)
        previous = self.velocity
        self.velocity = previous + max(-limit, min(limit, target - previous))
        self.position += (previous + self.velocity) / 2.0 * dt
        if self.velocity != 0.0:
            return
        if self._stop_then_fault is not None:
            code, self._stop_then_fault = self._stop_then_fault, None
            self._set_state(DriveState.FAULT, "stopped after fault reaction")
            self._emcy(code)
        elif self.state == DriveState.QUICK_STOP_ACTIVE and self._quick_stop_ends_disabled():
            self._set_state(DriveState.SWITCH_ON_DISABLED, "quick stop complete")

    def _quick_stop_ends_disabled(self) -> bool:
        if self.options.profile == Profile.ADI_AGV:
            return True  # that firmware drops to switch on disabled once stopped
        return 1 <= self.get(0x605A, default=6) <= 4

    def _publish(self) -> None:
        self._put(0x6041, 0, self.statusword())
        self._put(0x6061, 0, self.get(0x6060))
        self._put(0x606C, 0, round(self.velocity))
        self._put(0x6064, 0, wrap_int32(self.position))

    def _transmit(self, now: float) -> None:
        if self._boot_pending:
            return  # reset by NMT in this cycle: nothing until the boot-up message of the next
        period = self.get(0x1017) / 1000.0
        if period > 0 and now - self._last_heartbeat_t >= period - 1e-9:
            self._last_heartbeat_t = now
            if not self.inject.heartbeat_off:
                self._send(co.encode_heartbeat(self.node_id, self.nmt_state))
        if self.nmt_state != co.NmtState.OPERATIONAL:
            return
        for pdo in self._tpdos:
            payload = b"".join(self.node.get_data(i, s)[:size] for i, s, size in pdo.entries)
            last_t, last = self._tpdo_sent.get(pdo.cob_id, (float("-inf"), b""))
            timer_due = pdo.event_timer_s > 0 and now - last_t >= pdo.event_timer_s - 1e-9
            if payload != last or timer_due:
                self._tpdo_sent[pdo.cob_id] = (now, payload)
                self._send(co.Frame(pdo.cob_id, payload))

    def _send(self, frame: co.Frame) -> None:
        if self.inject.silent:
            return
        msg = can.Message(arbitration_id=frame.arbitration_id, data=frame.data, is_extended_id=False)
        # a drive on a dead bus keeps running; the watchdog on the far side notices
        with contextlib.suppress(can.CanError, OSError):
            self.bus.send(msg)
