"""The edge that owns the CAN bus: two CiA 402 wheel drives plus the supervisor's own frames.

Tick path, called from the control loop only (no threads, no notifier):

* :meth:`DriveBus.read` drains every frame that arrived since the last tick without blocking,
  feeds heartbeats, TPDOs and EMCYs to one :class:`~supervisor.actuation.drive_control.DriveController`
  per wheel, passes ResetRequests through the :class:`~supervisor.actuation.reset_panel.ResetRequestFilter`,
  and returns a :class:`DriveFeedback` (odometry, faults, reset request) for the core.
* :meth:`DriveBus.write` turns the core's :class:`~supervisor.vocabulary.StepResult` into
  frames: the EStop frame first in the tick that enters e-stop (and repeated while latched),
  NMT start where needed, one RPDO1 per drive every tick, the SupervisorHeartbeat and the NMT
  heartbeat (0x700 + ``supervisor_node_id``, what the drives' consumer heartbeat watches) at
  their periods. The twist goes through the :class:`~supervisor.actuation.accel_limit.AccelerationLimiter`;
  leaving a motion ramps down (controlled stop), e-stop resets it (quick stop).

Set-up path: :meth:`DriveBus.configure_drives` configures both drives by SDO
(:mod:`supervisor.actuation.drive_setup`) before the loop starts; a refused drive is the latched
fault ``drive_config`` in every :meth:`DriveBus.read`.

Nothing here raises into the loop: a failed send or receive (``can.CanError``, ``OSError``
such as ENETDOWN/ENOBUFS) is counted and reported as ``bus_error`` in the next
:meth:`read`. A frame received on one of the supervisor's own transmit ids means another node
uses our id: also ``bus_error``. That includes the drives' command ids (RPDO1..4 of both nodes):
our own frames never come back to us (no ``receive_own_messages``), so any RPDO received for our
drives is a command some other node sent them. CAN carries no sender identity: this detects
such a node, it cannot stop the drives from obeying its frames.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

import can

from supervisor.actuation import canopen_frames as co
from supervisor.actuation.accel_limit import AccelerationLimiter
from supervisor.actuation.cia402 import Controlword, DriveState
from supervisor.actuation.drive_control import DriveController
from supervisor.actuation.drive_setup import SetupReport, configure_drives
from supervisor.actuation.feedback import DriveFeedback
from supervisor.actuation.kinematics import BaseGeometry, Odometry
from supervisor.actuation.reset_panel import ResetRequestFilter, ResetVerdict
from supervisor.actuation.rx_budget import rx_budget
from supervisor.actuation.supervisor_frames import (
    Cause,
    EStopFields,
    HeartbeatFields,
    SupervisorFrameCodec,
    load_codec,
)
from supervisor.config.can import BusLogFormat, CanConfig
from supervisor.errors import BusOpenError
from supervisor.vocabulary import CommandAction, Fault, State, StepResult, elapsed

logger = logging.getLogger(__name__)

MAX_QUEUED_FRAME_AGE_S = 60.0  # older receive stamps than this are a clock jump, not a queue
# wall minus monotonic may move this much between two reads before it counts as a step: NTP slews
# far less; a preemption between the two clock reads can take a few ms
MAX_WALL_CLOCK_DRIFT_S = 0.05
DEFAULT_TICK_PERIOD_S = 0.02  # until the loop says its period (set_tick_period)
_MOTION_STATES = frozenset({State.EXECUTING, State.HOME})
_MOTION_ACTIONS = frozenset({CommandAction.NAVIGATE, CommandAction.HOME})


class FrameTap(Protocol):
    """Something that wants to see every frame this edge sends or receives (recorder, demo)."""

    def on_message_received(self, msg: can.Message) -> None: ...


def open_bus(cfg: CanConfig) -> can.BusABC:
    """Open the configured python-can bus (set-up path).

    Raises:
        BusOpenError: the interface is unknown or the channel cannot be opened.
    """
    try:
        if cfg.interface in ("socketcan", "virtual"):
            return can.Bus(interface=cfg.interface, channel=cfg.channel)
        return can.Bus(interface=cfg.interface, channel=cfg.channel, bitrate=cfg.bitrate)
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        raise BusOpenError(
            f"cannot open CAN interface {cfg.interface!r} channel {cfg.channel!r}: {exc}"
        ) from exc


def open_bus_log(path: Path, fmt: BusLogFormat, channel: str) -> can.Listener:
    """A python-can writer for the bus recording (set-up path).

    Raises:
        OSError: the file cannot be created.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == BusLogFormat.ASC:
        return can.ASCWriter(path)
    return can.CanutilsLogWriter(path, channel=channel)


class DriveBus:
    """Both wheel drives and the supervisor frames on one bus (see the module docstring)."""

    def __init__(
        self,
        cfg: CanConfig,
        bus: can.BusABC,
        codec: SupervisorFrameCodec | None = None,
        *,
        taps: list[FrameTap] | None = None,
        wall_clock: Callable[[], float] = time.time,
        monotonic_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._cfg = cfg
        self._bus = bus
        self._codec = codec or load_codec(cfg)
        self._geometry = BaseGeometry.from_config(cfg)
        self._odometry = Odometry(self._geometry)
        self.left = DriveController(cfg.left_node_id, cfg)
        self.right = DriveController(cfg.right_node_id, cfg)
        self._by_node = {cfg.left_node_id: self.left, cfg.right_node_id: self.right}
        self._reset_filter = ResetRequestFilter(self._codec, cfg.reset_release_timeout_s)
        self.taps: list[FrameTap] = list(taps or [])
        self._wall_clock = wall_clock
        self._monotonic_clock = monotonic_clock
        self._wall_offset: float | None = None  # wall minus monotonic clock at the last read
        self._stamps_suspect = False  # frames stamped before a wall-clock step may be queued
        self._bus_error: str | None = None
        self._reset_pending = False
        self._positions_changed = False
        self._refusal_logged: dict[ResetVerdict, float] = {}
        self._heartbeat_counter = 0
        self._estop_counter = 0
        self._last_heartbeat_t = float("-inf")
        self._last_nmt_heartbeat_t = float("-inf")
        self.limiter = AccelerationLimiter(cfg.limits, DEFAULT_TICK_PERIOD_S)
        self.setup_report: SetupReport | None = None
        self._last_estop_t = float("-inf")
        self._last_state: State | None = None
        self._active_faults: frozenset[Fault] = frozenset()
        self._closed = False
        self.counters: dict[str, int] = {
            "tx": 0,
            "rx": 0,
            "tx_errors": 0,
            "rx_errors": 0,
            "foreign_own_id": 0,
            "wall_clock_steps": 0,
            "rx_over_bus_rate": 0,  # reads that found more frames than the bus could carry
            "rx_deferred": 0,  # reads that left a backlog for the next tick (after a stall)
        }
        self._last_read_now: float | None = None
        self._rx_backlog = False  # the last read left a stall's backlog in the queue

    @classmethod
    def open(cls, cfg: CanConfig) -> DriveBus:
        """Open the configured bus (and the bus log, if configured) and build the edge.

        Raises:
            BusOpenError: the bus cannot be opened.
            OSError: the bus log cannot be created.
        """
        bus = open_bus(cfg)
        taps: list[FrameTap] = []
        if cfg.bus_log is not None:
            try:
                taps.append(open_bus_log(Path(cfg.bus_log), cfg.bus_log_format, cfg.channel))
            except OSError:
                bus.shutdown()
                raise
        return cls(cfg, bus, taps=taps)

    @property
    def bus(self) -> can.BusABC:
        return self._bus

    def set_tick_period(self, period_s: float) -> None:
        """The loop's nominal period: the limiter's largest step (the loop calls it)."""
        self.limiter = AccelerationLimiter(self._cfg.limits, period_s)

    def configure_drives(self, max_speed: tuple[float, float]) -> SetupReport:
        """Boot configuration of both drives by SDO, on a bus of its own (set-up path, blocking).

        ``max_speed``: the core's (m/s, rad/s) limits, for the drives' 0x607F. A refused drive
        is reported as ``drive_config`` by every later :meth:`read`.

        Raises:
            BusOpenError: the configuration's bus cannot be opened.
        """
        self.setup_report = configure_drives(self._cfg, max_speed, lambda: open_bus(self._cfg))
        return self.setup_report

    @property
    def reset_refusals(self) -> dict[str, int]:
        """How many ResetRequests were refused, by reason."""
        return {verdict.value: n for verdict, n in self._reset_filter.refused.items()}

    # --- read -----------------------------------------------------------------------------
    def read(self, now: float) -> DriveFeedback:
        """Drain the receive queue and conclude (tick path: never blocks, never raises)."""
        self._watch_wall_clock()
        # the first read, and reads that go on with a stall's backlog, have no rate to judge
        last, self._last_read_now = self._last_read_now, now
        since = math.inf if last is None or self._rx_backlog else now - last
        budget, bus_bound = rx_budget(self._cfg.bitrate, since)
        drained = False
        for _ in range(budget):
            try:
                msg = self._bus.recv(timeout=0.0)
            except (can.CanError, OSError, ValueError) as exc:
                self._note_bus_error("rx_errors", f"receive failed: {exc}")
                drained = True  # nothing more to judge this tick
                break
            if msg is None:
                self._stamps_suspect = False  # drained: whatever was stamped before a step is read
                drained = True
                break
            self.counters["rx"] += 1
            self._tap(msg)
            self._dispatch(msg, now)
        self._rx_backlog = not drained and not bus_bound
        if not drained:
            self._note_rx_backlog(budget, bus_bound, since)
        if self._positions_changed:  # once per tick, with both wheels' newest positions
            self._positions_changed = False
            self._update_odometry()
        reasons: dict[Fault, str] = {}
        for side, drive in (("left", self.left), ("right", self.right)):
            for fault, reason in drive.faults(now).items():
                reasons.setdefault(fault, f"{side} drive (node {drive.node_id}): {reason}")
        if self.setup_report is not None and self.setup_report.refused:
            reasons[Fault.DRIVE_CONFIG] = "; ".join(str(e) for e in self.setup_report.refused)
        if self._bus_error is not None:
            reasons[Fault.BUS_ERROR] = self._bus_error
            self._bus_error = None
        faults = frozenset(reasons)
        self._log_fault_changes(faults, reasons)
        reset, self._reset_pending = self._reset_pending, False
        return DriveFeedback(
            odometry=self._odometry.pose,
            faults=faults,
            reset_requested=reset,
            fault_reasons=reasons,
            drives=(self.left.snapshot(now), self.right.snapshot(now)),
        )

    def _dispatch(self, msg: can.Message, now: float) -> None:
        if msg.is_error_frame:
            self._note_bus_error("rx_errors", "error frame received")
            return
        if msg.is_extended_id or msg.is_remote_frame or msg.is_fd:
            return  # not part of our protocol
        cob_id = msg.arbitration_id
        data = bytes(msg.data)
        if cob_id == self._codec.reset_id:
            received_at = self._received_at(msg, now)
            known = received_at is not None
            at = received_at if received_at is not None else now
            verdict = self._reset_filter.offer(cob_id, data, at, timing_known=known)
            if verdict == ResetVerdict.ACCEPTED:
                logger.info("reset request accepted from panel id 0x%03X", cob_id)
                self._reset_pending = True
            elif verdict not in (ResetVerdict.RELEASED, ResetVerdict.HELD) and elapsed(
                self._refusal_logged.get(verdict, float("-inf")), now, 1.0
            ):  # a forger or a broken panel must not flood the log: once a second per reason
                self._refusal_logged[verdict] = now
                logger.warning(
                    "reset request refused: %s (%d so far)",
                    verdict.value,
                    self._reset_filter.refused[verdict],
                )
            return
        if cob_id in (self._codec.heartbeat_id, self._codec.estop_id):
            self.counters["foreign_own_id"] += 1
            self._note_bus_error(None, f"another node sends on our id 0x{cob_id:03X}")
            return
        function, node_id = cob_id & 0x780, cob_id & 0x07F
        drive = self._by_node.get(node_id)
        if drive is None:
            return
        if function in co.RPDO_COB_BASES:
            self.counters["foreign_own_id"] += 1
            self._note_bus_error(None, f"another node sends commands to node {node_id} on 0x{cob_id:03X}")
        elif function == co.HEARTBEAT_COB_BASE:
            state = co.decode_heartbeat(data)
            if state is not None:
                drive.on_heartbeat(state, now)
        elif function == co.PDO_COB_BASE[co.Pdo.TPDO1]:
            tpdo1 = co.decode_tpdo1(data)
            if tpdo1 is not None:
                before = drive.drive_state
                drive.on_tpdo1(tpdo1, now)
                if drive.drive_state != before:
                    logger.info("drive node %d: %s -> %s", node_id, before, drive.drive_state)
        elif function == co.PDO_COB_BASE[co.Pdo.TPDO2]:
            tpdo2 = co.decode_tpdo2(data)
            if tpdo2 is not None:
                drive.on_tpdo2(tpdo2)
                self._positions_changed = True
        elif function == co.EMCY_COB_BASE:
            emcy = co.decode_emcy(node_id, data)
            if emcy is not None:
                if not emcy.is_reset:
                    logger.warning(
                        "drive node %d EMCY 0x%04X: %s", node_id, emcy.error_code, emcy.description()
                    )
                drive.on_emcy(emcy)

    def _update_odometry(self) -> None:
        left, right = self.left.position_actual, self.right.position_actual
        if left is not None and right is not None:
            self._odometry.update(left, right)

    def _log_fault_changes(self, faults: frozenset[Fault], reasons: dict[Fault, str]) -> None:
        for fault in sorted(faults - self._active_faults):
            logger.warning("fault %s: %s", fault.value, reasons[fault])
        for fault in sorted(self._active_faults - faults):
            logger.info("fault %s cleared", fault.value)
        self._active_faults = faults

    # --- write ----------------------------------------------------------------------------
    def write(self, result: StepResult, now: float) -> None:
        """Send this tick's frames for the core's decision (tick path: never raises)."""
        state, command = result.state, result.command
        latched = state == State.ESTOP
        cause = Cause.from_text(result.causes[0]) if result.causes else Cause.NONE
        entering_estop = latched and self._last_state != State.ESTOP
        self._last_state = state
        if latched and (entering_estop or elapsed(self._last_estop_t, now, self._cfg.estop_repeat_period_s)):
            self._send_estop(cause, now)
        want_motion = state in _MOTION_STATES and command.action in _MOTION_ACTIONS
        enabled = all(d.drive_state == DriveState.OPERATION_ENABLED for d in (self.left, self.right))
        if latched or (want_motion and not enabled):
            self.limiter.reset(now)  # quick stop (or still powering up): the demand is zero at once
        else:
            target = (command.linear, command.angular) if want_motion else (0.0, 0.0)
            self.limiter.step(*target, now)
        left_v, right_v = self._geometry.wheel_velocities(self.limiter.linear, self.limiter.angular)
        for drive, velocity in ((self.left, left_v), (self.right, right_v)):
            plan = drive.plan(
                want_motion=want_motion, target_velocity=velocity, latched=latched, now=now,
                ramping=self.limiter.moving,
            )  # fmt: skip
            if plan.nmt_start:
                self._send(co.encode_nmt(co.NmtCommand.START, drive.node_id))
            self._send(co.encode_rpdo1(drive.node_id, co.Rpdo1(int(plan.controlword), plan.target_velocity)))
        if elapsed(self._last_heartbeat_t, now, self._cfg.supervisor_heartbeat_period_s):
            self._last_heartbeat_t = now
            self._send(
                self._codec.encode_heartbeat(
                    HeartbeatFields(
                        state=state,
                        cause=cause,
                        speed_scale=result.speed_scale,
                        faults=self._active_faults,
                        latched=latched,
                        motion_allowed=want_motion,
                        counter=self._heartbeat_counter,
                    )
                )
            )
            self._heartbeat_counter = (self._heartbeat_counter + 1) % 256
        if elapsed(self._last_nmt_heartbeat_t, now, self._cfg.nmt_heartbeat_period_s):
            self._last_nmt_heartbeat_t = now
            self._send(co.encode_heartbeat(self._cfg.supervisor_node_id, co.NmtState.OPERATIONAL))

    def emergency_stop(self, cause: str, now: float) -> None:
        """Best-effort quick stop of both drives and an EStop frame (shutdown and crash path).

        ``cause`` is the loop's stop cause (``shutdown``, ``internal_error``), sent as its code.
        """
        self._send_estop(Cause.from_text(cause), now)
        for drive in (self.left, self.right):
            self._send(co.encode_rpdo1(drive.node_id, co.Rpdo1(int(Controlword.QUICK_STOP), 0)))

    def _send_estop(self, cause: Cause, now: float) -> None:
        self._last_estop_t = now
        self._send(self._codec.encode_estop(EStopFields(cause, True, self._estop_counter)))
        self._estop_counter = (self._estop_counter + 1) % 256

    def _received_at(self, msg: can.Message, now: float) -> float | None:
        """When ``msg`` arrived, on the loop clock ``now`` runs on; ``None`` when that is unknown.

        The kernel (and the virtual bus) stamp each frame on receipt with wall-clock time. Frames
        that waited in the socket queue through a loop stall keep their own spacing this way, so a
        button held through the stall is not mistaken for a release and a new press. A frame
        without a stamp is taken to arrive ``now``. After a wall-clock step (an NTP correction)
        the frames still queued carry stamps from before it: their age, measured on the stepped
        clock, is wrong by the step, so they (and any implausible stamp) have no known arrival.
        """
        if msg.timestamp <= 0.0:
            return now
        if self._stamps_suspect:
            return None
        age = self._wall_clock() - msg.timestamp
        return now - age if 0.0 <= age <= MAX_QUEUED_FRAME_AGE_S else None

    def _watch_wall_clock(self) -> None:
        """Notice a step of the wall clock (which stamps the frames) against the monotonic one."""
        offset = self._wall_clock() - self._monotonic_clock()
        previous, self._wall_offset = self._wall_offset, offset
        if previous is not None and abs(offset - previous) > MAX_WALL_CLOCK_DRIFT_S:
            self.counters["wall_clock_steps"] += 1
            self._stamps_suspect = True
            logger.warning(
                "wall clock stepped by %+.3f s: queued frames are judged without their receive stamps",
                offset - previous,
            )

    def _send(self, frame: co.Frame) -> bool:
        msg = can.Message(
            arbitration_id=frame.arbitration_id,
            data=frame.data,
            is_extended_id=False,
            is_rx=False,
            channel=self._cfg.channel,
        )
        try:
            self._bus.send(msg, timeout=0.005)
        except (can.CanError, OSError, ValueError) as exc:
            self._note_bus_error("tx_errors", f"send 0x{frame.arbitration_id:03X} failed: {exc}")
            return False
        self.counters["tx"] += 1
        msg.timestamp = self._wall_clock()
        self._tap(msg)
        return True

    def _note_rx_backlog(self, budget: int, bus_bound: bool, since: float) -> None:
        if not bus_bound:  # a backlog after a stall: read over the next ticks
            self.counters["rx_deferred"] += 1
            return
        self._note_bus_error("rx_over_bus_rate", (
            f"more than {budget} frames received in {since * 1000:.0f} ms, more than a "
            f"{self._cfg.bitrate} bit/s bus can carry: frames injected on this computer?"))

    def _note_bus_error(self, counter: str | None, reason: str) -> None:
        if counter is not None:
            self.counters[counter] += 1
        if self._bus_error is None:
            self._bus_error = reason

    def _tap(self, msg: can.Message) -> None:
        for tap in self.taps:
            try:
                tap.on_message_received(msg)
            except Exception:  # a broken recorder must not stop the drives
                logger.exception("bus tap %r failed; removed", tap)
                self.taps.remove(tap)
                break

    def close(self) -> None:
        """Stop the taps and shut the bus down (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for tap in self.taps:
            stop = getattr(tap, "stop", None)
            if callable(stop):
                try:
                    stop()
                except Exception:
                    logger.exception("closing bus tap %r failed", tap)
        self._bus.shutdown()
