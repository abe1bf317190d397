"""What the supervisor tells one CiA 402 drive each tick, and what it concludes from its answers.

Pure (values and ``now`` in, values out): the edge (:mod:`supervisor.actuation.drive_bus`) feeds
it decoded heartbeats, TPDOs and EMCYs and sends what :meth:`DriveController.plan` returns.

Policy:

* **Power only when motion is allowed.** While the core commands navigate/home the drive is
  walked to *operation enabled* (shutdown → switch on → enable operation, one step per confirmed
  statusword) and gets its target velocity; the velocity stays 0 until the statusword confirms
  *operation enabled*. Power-up must finish within ``enable_timeout_s``.
* **A controlled stop when the core stops a motion** (STOP, hand lost, max duration: not latched):
  the drive stays in *operation enabled* while the acceleration limiter ramps the demand to zero
  (the drive's own profile deceleration 0x6084 ramps with it), and gets *disable voltage* once the
  demand is zero and the drive at standstill, within ``stop_timeout_s``.
* **A quick stop when latched** (ESTOP, every fault): a drive in *operation enabled* gets the
  quick-stop controlword (ramp 0x6085); the statusword must leave *operation enabled* within
  ``quick_stop_confirm_timeout_s``; at standstill it gets *disable voltage*; it must be disabled
  within ``stop_timeout_s``. Any miss is a ``drive_fault``. The deadlines are judged over the
  stop window, on every statusword received, not on the one a tick happens to see: the window
  closes only once the drive has reported no powered state (*operation enabled*, *quick stop
  active*) for ``drive_feedback_timeout_s``, so a drive that flickers back to *operation enabled*
  misses its deadline instead of restarting it. A drive that drops to *switch on disabled* by
  itself after the quick stop (as the ADI firmware does) has simply arrived.
* **A drive that leaves operation enabled by itself** while it is commanded to stay there (it
  confirmed *operation enabled* and still gets *enable operation*) is a ``drive_fault``, even for
  one statusword between two ticks.
* **Faults.** Statusword fault / fault reaction, an EMCY, an undefined statusword, the wrong
  mode of operation while enabled, or a missed deadline: ``drive_fault``. A missed deadline holds
  until the stop window has closed with the drive in *switch on disabled*. An EMCY holds until
  the statusword shows the fault is gone (it left *fault* for *switch on disabled*, or it is not
  in *fault* after our fault reset): an EMCY "error reset" (0x0000) is no evidence, since any
  node can send one. No heartbeat within
  ``drive_heartbeat_timeout_s``, a non-operational NMT state, or no statusword within
  ``drive_feedback_timeout_s``: ``drive_heartbeat_lost``. Nothing heard yet counts as lost.
* **Fault reset only while latched.** A faulted drive gets a fault-reset edge at most every
  ``fault_reset_retry_s``, the first one only after it has been faulted that long (so the fault is
  reported on the heartbeat, in status and journal before it is acknowledged), and only while the
  core is latched in e-stop: that takes the drive to *switch on disabled* (no power); the latch,
  not the drive, decides when motion may resume.
"""

from __future__ import annotations

from dataclasses import dataclass

from supervisor.actuation.canopen_frames import PROFILE_VELOCITY_MODE, Emcy, NmtState, Tpdo1, Tpdo2
from supervisor.actuation.cia402 import Controlword, DriveState, controlword_towards, decode_statusword
from supervisor.config.can import CanConfig
from supervisor.vocabulary import Fault, elapsed

_NEVER = float("-inf")
_POWERED = frozenset({DriveState.OPERATION_ENABLED, DriveState.QUICK_STOP_ACTIVE})


@dataclass(frozen=True, slots=True)
class DrivePlan:
    """What to send to one drive this tick."""

    controlword: Controlword
    target_velocity: int
    nmt_start: bool = False


@dataclass(frozen=True, slots=True)
class DriveSnapshot:
    """Last known state of one drive (for logs, status and the demo)."""

    node_id: int
    nmt_state: NmtState | None
    drive_state: DriveState | None
    statusword: int | None
    velocity_actual: int | None
    position_actual: int | None
    heartbeat_age_s: float | None


class DriveController:
    """Per-drive bookkeeping and the controlword policy (see the module docstring)."""

    def __init__(self, node_id: int, cfg: CanConfig) -> None:
        self.node_id = node_id
        self._cfg = cfg
        self._heartbeat_t = _NEVER
        self._nmt_state: NmtState | None = None
        self._tpdo1_t = _NEVER
        self._tpdo1: Tpdo1 | None = None
        self._tpdo2: Tpdo2 | None = None
        self._drive_state: DriveState | None = None
        self._emcy: Emcy | None = None
        self._stopping_since: float | None = None  # the stop window (see the module docstring)
        self._enabled_t = _NEVER  # the last statusword that said operation enabled
        self._powered_t = _NEVER  # ... that said operation enabled or quick stop active
        self._holding_enabled = False  # confirmed operation enabled and commanded to stay there
        self._controlled_since: float | None = None  # a controlled stop (not latched) since
        self._enabling_since: float | None = None
        self._deadline_missed: str | None = None
        self._fault_reset_t = _NEVER
        self._faulted_since: float | None = None
        self._fault_reset_pending_check = False
        self._nmt_start_t = _NEVER
        self._last_controlword = Controlword.DISABLE_VOLTAGE

    # --- feedback -------------------------------------------------------------------------
    def on_heartbeat(self, state: NmtState, now: float) -> None:
        self._heartbeat_t = now
        self._nmt_state = state

    def on_tpdo1(self, pdo: Tpdo1, now: float) -> None:
        self._tpdo1_t = now
        self._tpdo1 = pdo
        previous = self._drive_state
        state = self._drive_state = decode_statusword(pdo.statusword)
        if self._fault_reset_pending_check and state not in (DriveState.FAULT, None):
            # the drive took the fault reset: whatever its EMCY said is acknowledged
            self._emcy = None
            self._fault_reset_pending_check = False
        if previous == DriveState.FAULT and state == DriveState.SWITCH_ON_DISABLED:
            self._emcy = None
        if state in _POWERED:
            self._powered_t = now
        if state == DriveState.OPERATION_ENABLED:
            self._enabled_t = now
        elif self._holding_enabled and self._deadline_missed is None:
            self._deadline_missed = f"left operation enabled by itself (statusword {state})"

    def on_tpdo2(self, pdo: Tpdo2) -> None:
        self._tpdo2 = pdo

    def on_emcy(self, emcy: Emcy) -> None:
        if not emcy.is_reset:  # an error reset clears nothing: only the statusword does
            self._emcy = emcy

    # --- conclusions ----------------------------------------------------------------------
    @property
    def drive_state(self) -> DriveState | None:
        return self._drive_state

    @property
    def position_actual(self) -> int | None:
        return None if self._tpdo2 is None else self._tpdo2.position_actual

    def faults(self, now: float) -> dict[Fault, str]:
        """Active faults of this drive, each with a short reason for the log."""
        out: dict[Fault, str] = {}
        cfg = self._cfg
        if self._heartbeat_t == _NEVER:
            out[Fault.DRIVE_HEARTBEAT_LOST] = "no heartbeat yet"
        elif now - self._heartbeat_t > cfg.drive_heartbeat_timeout_s:
            out[Fault.DRIVE_HEARTBEAT_LOST] = f"heartbeat {now - self._heartbeat_t:.3f}s old"
        elif self._nmt_state != NmtState.OPERATIONAL:
            out[Fault.DRIVE_HEARTBEAT_LOST] = f"NMT state {self._nmt_state.name if self._nmt_state else None}"
        elif now - self._tpdo1_t > cfg.drive_feedback_timeout_s:
            out[Fault.DRIVE_HEARTBEAT_LOST] = (
                "no statusword TPDO" if self._tpdo1 is None else "statusword stale"
            )
        reasons: list[str] = []
        if self._tpdo1 is not None:
            if self._drive_state is None:
                reasons.append(f"undefined statusword 0x{self._tpdo1.statusword:04X}")
            elif self._drive_state in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE):
                reasons.append(f"statusword {self._drive_state.value}")
            elif (
                self._drive_state == DriveState.OPERATION_ENABLED
                and self._tpdo1.mode_display != PROFILE_VELOCITY_MODE
            ):
                reasons.append(
                    f"mode of operation {self._tpdo1.mode_display}, expected {PROFILE_VELOCITY_MODE}"
                )
        if self._emcy is not None:
            reasons.append(f"EMCY 0x{self._emcy.error_code:04X} {self._emcy.description()}")
        if self._deadline_missed is not None:
            reasons.append(self._deadline_missed)
        if reasons:
            out[Fault.DRIVE_FAULT] = "; ".join(reasons)
        return out

    def snapshot(self, now: float) -> DriveSnapshot:
        return DriveSnapshot(
            node_id=self.node_id,
            nmt_state=self._nmt_state,
            drive_state=self._drive_state,
            statusword=None if self._tpdo1 is None else self._tpdo1.statusword,
            velocity_actual=None if self._tpdo1 is None else self._tpdo1.velocity_actual,
            position_actual=self.position_actual,
            heartbeat_age_s=None if self._heartbeat_t == _NEVER else now - self._heartbeat_t,
        )

    # --- commands -------------------------------------------------------------------------
    def plan(
        self, *, want_motion: bool, target_velocity: int, latched: bool, now: float, ramping: bool = False
    ) -> DrivePlan:
        """The controlword and velocity for this tick (tick path: no I/O).

        ``ramping``: the acceleration limiter's demand is not zero yet (a controlled stop keeps
        the drive enabled until it is, and the drive has reached standstill).
        """
        nmt_start = self._nmt_state != NmtState.OPERATIONAL and elapsed(
            self._nmt_start_t, now, self._cfg.nmt_start_retry_s
        )
        if nmt_start:
            self._nmt_start_t = now
        faulted = self._drive_state == DriveState.FAULT or self._emcy is not None
        if not faulted:
            self._faulted_since = None
        elif self._faulted_since is None:
            self._faulted_since = now
        controlword, velocity = (
            self._plan_motion(target_velocity, now)
            if want_motion
            else self._plan_stop(latched=latched, now=now, target_velocity=target_velocity, ramping=ramping)
        )
        self._last_controlword = controlword
        return DrivePlan(controlword, velocity, nmt_start)

    def _plan_motion(self, target_velocity: int, now: float) -> tuple[Controlword, int]:
        self._stopping_since = self._controlled_since = None
        state = self._drive_state
        if state == DriveState.OPERATION_ENABLED:
            self._enabling_since = None
            self._holding_enabled = True
            return Controlword.ENABLE_OPERATION, target_velocity
        self._holding_enabled = False
        if self._enabling_since is None:
            self._enabling_since = now
        elif now - self._enabling_since > self._cfg.enable_timeout_s and self._deadline_missed is None:
            self._deadline_missed = f"not enabled within {self._cfg.enable_timeout_s}s (state {state})"
        if state is None or state == DriveState.FAULT:
            return Controlword.DISABLE_VOLTAGE, 0  # a fault is reset only while latched
        if state == DriveState.QUICK_STOP_ACTIVE and not self._at_standstill():
            return Controlword.QUICK_STOP, 0  # finish the stop first: disabling now would let it coast
        step = controlword_towards(state, DriveState.OPERATION_ENABLED)
        return (Controlword.DISABLE_VOLTAGE if step is None else step), 0

    def _controlled_stop(self, now: float, target_velocity: int, ramping: bool) -> tuple[Controlword, int]:
        """STOP: stay enabled on the limiter's ramp (and 0x6084), disable once at standstill."""
        if self._controlled_since is None:
            self._controlled_since = now
        timeout = self._cfg.stop_timeout_s
        if now - self._controlled_since > timeout and self._deadline_missed is None:
            self._deadline_missed = f"not at standstill within {timeout}s of a controlled stop"
        if ramping or not self._at_standstill():
            return Controlword.ENABLE_OPERATION, target_velocity
        return Controlword.DISABLE_VOLTAGE, 0  # transition 9: stopped, now remove power

    def _at_standstill(self) -> bool:
        velocity = self._tpdo1.velocity_actual if self._tpdo1 is not None else 0
        return abs(velocity) <= self._cfg.standstill_counts_per_s

    def _plan_stop(
        self, *, latched: bool, now: float, target_velocity: int, ramping: bool
    ) -> tuple[Controlword, int]:
        cfg = self._cfg
        self._enabling_since = None
        self._holding_enabled = False
        state = self._drive_state
        if not latched and state == DriveState.OPERATION_ENABLED and self._stopping_since is None:
            return self._controlled_stop(now, target_velocity, ramping)
        self._controlled_since = None
        stopped = state not in _POWERED and now - self._powered_t >= cfg.drive_feedback_timeout_s
        if not stopped:
            if self._stopping_since is None:
                self._stopping_since = now
            if self._deadline_missed is None:
                if self._enabled_t - self._stopping_since > cfg.quick_stop_confirm_timeout_s:
                    self._deadline_missed = (
                        f"quick stop not confirmed within {cfg.quick_stop_confirm_timeout_s}s"
                        + ("" if state == DriveState.OPERATION_ENABLED else " (operation enabled again)")
                    )
                elif self._powered_t - self._stopping_since > cfg.stop_timeout_s:
                    self._deadline_missed = f"not at standstill within {cfg.stop_timeout_s}s"
            if state == DriveState.QUICK_STOP_ACTIVE and self._at_standstill():
                return Controlword.DISABLE_VOLTAGE, 0  # transition 12: stopped, now remove power
            if state in _POWERED:
                return Controlword.QUICK_STOP, 0
        else:
            self._stopping_since = None
            if state == DriveState.SWITCH_ON_DISABLED:
                self._deadline_missed = None  # a missed deadline holds until the drive is safely off
        if (
            latched
            and self._faulted_since is not None
            and elapsed(self._faulted_since, now, cfg.fault_reset_retry_s)
            and self._last_controlword != Controlword.FAULT_RESET
            and elapsed(self._fault_reset_t, now, cfg.fault_reset_retry_s)
            and now - self._heartbeat_t <= cfg.drive_heartbeat_timeout_s
        ):
            self._fault_reset_t = now
            self._fault_reset_pending_check = True
            return Controlword.FAULT_RESET, 0
        return Controlword.DISABLE_VOLTAGE, 0
