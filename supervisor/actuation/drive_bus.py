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

Boot: :meth:`DriveBus.configure_drives` starts each drive's boot process
(:mod:`supervisor.actuation.drive_boot`, threads of its own: probe, configure by SDO, start).
Until a drive is *configured* it is the latched fault ``drive_config`` in every
:meth:`DriveBus.read`, with its phase as the reason (waiting for boot-up, configuring k of n,
refused: why), and nothing else is concluded from it (no ``drive_heartbeat_lost`` for a drive
that is not configured). A configured drive that reboots (a boot-up message, a pre-operational
heartbeat after it was operational, a heartbeat that stopped and came back) is ``drive_config``
again at once, naming the drive and what it did, and its boot process runs again; once it is
configured again the fault clears and an operator reset resumes (no daemon restart).

Nothing here raises into the loop: a failed send or receive (``can.CanError``, ``OSError``
such as ENETDOWN/ENOBUFS) is counted and reported as ``bus_error`` in the next
:meth:`read`. A frame received on one of the supervisor's own transmit ids means another node
uses our id: also ``bus_error``. That includes the drives' command ids (RPDO1..4 of both nodes),
our NMT heartbeat 0x700 + ``supervisor_node_id`` (what the drives' dead-man watches: a second
master, e.g. an old daemon still running, would keep it fed) and NMT commands on 0x000 other than
the boot process's own (it announces each one before sending it on its bus): our own frames
never come back to us (no ``receive_own_messages``), so any such frame is some other node's.
CAN carries no sender identity: this detects such a node, it cannot stop the drives from
obeying its frames.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

import can

from supervisor.actuation import canopen_frames as co
from supervisor.actuation.accel_limit import AccelerationLimiter
from supervisor.actuation.cia402 import Controlword, DriveState
from supervisor.actuation.drive_boot import REBOOTED, BootMaster, BootPhase, settle_time_s
from supervisor.actuation.drive_control import DriveController
from supervisor.actuation.drive_setup import SetupReport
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
OWN_NMT_WINDOW_S = 5.0  # an NMT command the boot process announced comes back within this
_MOTION_STATES = frozenset({State.EXECUTING, State.HOME})
_MOTION_ACTIONS = frozenset({CommandAction.NAVIGATE, CommandAction.HOME})


class PeriodicDue:
    """A periodic frame sent from the tick at its configured period, not rounded up to ticks:
    due times are phase-locked (the next is the last due time plus the period), so the mean
    interval is the period; after a stall of more than a period it restarts from ``now`` instead
    of sending a burst (:mod:`supervisor.config.heartbeats` refuses periods the loop cannot keep)."""

    def __init__(self, period_s: float) -> None:
        self._period = period_s
        self._next = float("-inf")

    def due(self, now: float) -> bool:
        if now < self._next - 1e-9:
            return False
        late = now - self._next
        self._next = now + self._period if late >= self._period else self._next + self._period
        return True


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
        self._nmt_heartbeat_id = co.HEARTBEAT_COB_BASE + cfg.supervisor_node_id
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
        self._heartbeat_due = PeriodicDue(cfg.supervisor_heartbeat_period_s)
        self._nmt_heartbeat_due = PeriodicDue(cfg.nmt_heartbeat_period_s)
        self.limiter = AccelerationLimiter(cfg.limits, DEFAULT_TICK_PERIOD_S)
        self._boot: BootMaster | None = None
        self._reboots: dict[int, tuple[str, int]] = {}  # node -> (what it did, its generation then)
        self._operational_in: dict[int, int] = {}  # node -> generation it reported operational in
        self._generation_seen: dict[int, int] = {}  # node -> the configuration this edge last used
        # node -> (last heartbeat, its generation, measured on receive stamps, the tick that read it)
        self._heard: dict[int, tuple[float, int, bool, float]] = {}
        self._own_nmt: deque[tuple[bytes, float, float]] = deque(maxlen=64)  # (data, until, sent at)
        self._own_nmt_lock = threading.Lock()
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

    def configure_drives(self, max_speed: tuple[float, float], *, wait: bool = True) -> SetupReport:
        """Start both drives' boot processes on a bus of their own (set-up path).

        ``max_speed``: the core's (m/s, rad/s) limits, for the drives' 0x607F. ``wait``: block
        until both have settled (configured, refused, or waiting for a boot-up that has not come;
        at most :func:`~supervisor.actuation.drive_boot.settle_time_s`); the daemon does not
        wait, its loop runs latched meanwhile. A drive not configured is ``drive_config`` in
        every :meth:`read`.

        Raises:
            BusOpenError: the boot bus cannot be opened.
        """
        self._boot = BootMaster(self._cfg, max_speed, lambda: open_bus(self._cfg), on_nmt=self._announce_nmt)
        if wait:
            self._boot.wait_settled(settle_time_s(self._cfg))
        return self._boot.report()

    @property
    def setup_report(self) -> SetupReport | None:
        """Where each drive's boot stands now (``None``: no boot process was started)."""
        return None if self._boot is None else self._boot.report()

    def _announce_nmt(self, frame: co.Frame) -> None:
        """The boot process (its own thread) is about to send this NMT command: ours."""
        with self._own_nmt_lock:
            self._own_nmt.append((frame.data, self._monotonic_clock() + OWN_NMT_WINDOW_S, self._wall_clock()))

    def _is_own_nmt(self, data: bytes, stamp: float) -> bool:
        """One of the boot process's NMT commands: the same bytes, received (``stamp``, wall clock
        as frames are stamped) within :data:`OWN_NMT_WINDOW_S` of its announcement. Judged on the
        receive stamp, not on when a tick reads it: at start-up the loop first reads after the
        first boot has settled (17 s with a silent drive and the defaults), and took the boot's
        own commands for another master's. Without a sound stamp: on the loop clock."""
        with self._own_nmt_lock:
            now = self._monotonic_clock()
            on_stamp = stamp > 0.0 and not self._stamps_suspect
            for k, (sent, until, wall) in enumerate(self._own_nmt):
                fits = wall - 1.0 <= stamp <= wall + OWN_NMT_WINDOW_S if on_stamp else now <= until
                if sent == data and fits:
                    del self._own_nmt[k]
                    return True
            return False

    def _not_configured(self, side: str, node_id: int) -> str | None:
        """Why this drive may not be powered (its boot phase, a reboot seen), or ``None``."""
        if self._boot is None:
            return None  # no boot process (a tool driving preconfigured drives)
        status = self._boot.status(node_id)
        seen = self._reboots.get(node_id)
        known = self._generation_seen.get(node_id)
        if seen is None and known is not None and status.generation > known:
            # configured again since this edge last used it, its reboot handled by the boot
            # process before a tick read it (a fast configuration): latched like any reboot
            what = "rebooted and was configured again"
            self._reboots[node_id] = (what, known)
            self._fresh_controller(node_id)
            logger.warning("drive_config: %s drive (node %d) %s: latched", side, node_id, what)
            return f"{side} drive (node {node_id}) {what}"
        if status.phase == BootPhase.CONFIGURED and (seen is None or status.generation > seen[1]):
            if seen is not None:
                del self._reboots[node_id]
                logger.warning(
                    "drive_config: %s drive (node %d) configured again after it %s; an operator "
                    "reset resumes", side, node_id, seen[0],
                )  # fmt: skip
            self._generation_seen[node_id] = status.generation
            return None
        if status.phase == BootPhase.REFUSED and seen is None:
            return str(status.refused)
        cause = seen[0] if seen is not None else status.cause
        head = f"{side} drive (node {node_id})" + (f" {cause}" if cause else "")
        if seen is not None and status.phase == BootPhase.CONFIGURED:
            return f"{head}: to be configured again"
        return f"{head}: {status.describe()}"

    def _watch_reboot(
        self, drive: DriveController, state: co.NmtState, at: float, stamp: float, now: float
    ) -> DriveController:
        """A configured drive's heartbeat that shows it rebooted: latch, boot it again. Returns the
        drive's controller (a fresh one after a reboot: nothing it concluded before holds).
        ``at``: when it arrived on the loop clock; ``stamp``: its receive stamp (wall clock);
        ``now``: the tick reading it. The gap between two heartbeats is measured on their receive
        stamps where they are sound: a loop that stalled reads queued heartbeats late, but they
        were not late. And only between heartbeats read in ticks that far apart: two read in one
        drain of the queue with a gap between them lost the frames between in the socket buffer
        while nobody read it (the first tick after start-up, which waits for the boot, read a
        17 s gap so on vcan), not from the drive."""
        if self._boot is None:
            return drive
        node_id = drive.node_id
        status = self._boot.status(node_id)
        if 0.0 < stamp < status.configured_wall:
            return drive  # queued since before its configuration (the boot-up it was configured after)
        on_stamps = stamp > 0.0 and not self._stamps_suspect
        at = stamp if on_stamps else at
        last = self._heard.get(node_id)
        self._heard[node_id] = (at, status.generation, on_stamps, now)
        if status.phase != BootPhase.CONFIGURED or node_id in self._reboots:
            return drive
        what = None
        if state == co.NmtState.BOOT_UP:
            what = REBOOTED
        elif state == co.NmtState.PRE_OPERATIONAL and self._operational_in.get(node_id) == status.generation:
            what = "reported pre-operational after operational (a reset or a reboot)"
        elif (
            last is not None
            and last[1:3] == (status.generation, on_stamps)  # the same boot, the same clock
            and at - last[0] > self._cfg.drive_heartbeat_timeout_s
            and now - last[3] > self._cfg.drive_heartbeat_timeout_s  # read that far apart: it was quiet
        ):
            what = f"stopped its heartbeat for {at - last[0]:.1f} s and came back"
        if state == co.NmtState.OPERATIONAL:
            self._operational_in[node_id] = status.generation
        if what is None:
            return drive
        self._reboots[node_id] = (what, status.generation)
        side = "left" if drive is self.left else "right"
        logger.warning("drive_config: %s drive (node %d) %s: latched, configuring it again",
                       side, node_id, what)  # fmt: skip
        self._boot.restart(node_id, what)
        return self._fresh_controller(node_id)

    def _fresh_controller(self, node_id: int) -> DriveController:
        """A new controller for a drive that rebooted: nothing the old one concluded holds."""
        fresh = DriveController(node_id, self._cfg)
        if self.left.node_id == node_id:
            self.left = fresh
        else:
            self.right = fresh
        self._by_node[node_id] = fresh
        return fresh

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
        not_configured: list[str] = []
        for side, drive in (("left", self.left), ("right", self.right)):
            own = drive.faults(now)
            why = self._not_configured(side, drive.node_id)
            if why is not None:
                not_configured.append(why)
                # until it is configured nothing it says counts; that it is not heard at all
                # (waiting for its boot-up) is still true, and keeps the daemon from READY=1
                phase = None if self._boot is None else self._boot.status(drive.node_id).phase
                age = drive.snapshot(now).heartbeat_age_s
                silent = age is None or age > self._cfg.drive_heartbeat_timeout_s
                lost = own.get(Fault.DRIVE_HEARTBEAT_LOST)
                keep = phase is BootPhase.WAITING and silent and lost is not None
                own = {Fault.DRIVE_HEARTBEAT_LOST: lost} if keep and lost is not None else {}
            for fault, reason in own.items():
                reasons.setdefault(fault, f"{side} drive (node {drive.node_id}): {reason}")
        if not_configured:
            reasons[Fault.DRIVE_CONFIG] = "; ".join(not_configured)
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
        if cob_id in (self._codec.heartbeat_id, self._codec.estop_id, self._nmt_heartbeat_id):
            self.counters["foreign_own_id"] += 1
            self._note_bus_error(None, f"another node sends on our id 0x{cob_id:03X}")
            return
        if cob_id == co.NMT_COB_ID:
            if not self._is_own_nmt(data, msg.timestamp):
                self.counters["foreign_own_id"] += 1
                self._note_bus_error(None, f"another node sends NMT commands (0x000 {data.hex(' ')})")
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
                heard = self._received_at(msg, now)
                drive = self._watch_reboot(drive, state, now if heard is None else heard, msg.timestamp, now)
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
            if plan.nmt_start and self._boot_done(drive.node_id):  # never into a boot in progress
                self._send(co.encode_nmt(co.NmtCommand.START, drive.node_id))
            self._send(co.encode_rpdo1(drive.node_id, co.Rpdo1(int(plan.controlword), plan.target_velocity)))
        if self._heartbeat_due.due(now):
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
        if self._nmt_heartbeat_due.due(now):
            self._send(co.encode_heartbeat(self._cfg.supervisor_node_id, co.NmtState.OPERATIONAL))

    def _boot_done(self, node_id: int) -> bool:
        if self._boot is None:
            return True
        return self._boot.status(node_id).phase == BootPhase.CONFIGURED and node_id not in self._reboots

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
        if self._boot is not None:
            self._boot.close()
        for tap in self.taps:
            stop = getattr(tap, "stop", None)
            if callable(stop):
                try:
                    stop()
                except Exception:
                    logger.exception("closing bus tap %r failed", tap)
        self._bus.shutdown()
