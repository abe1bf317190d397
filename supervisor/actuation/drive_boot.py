"""The boot process of each drive (CiA 302-2 "boot slave"), on threads of its own, off the tick.

One :class:`BootMaster` owns a canopen network on a bus of its own (SDO client, canopen's
notifier thread) and one :class:`DriveBoot` thread per drive. Each drive goes through phases
(:class:`BootPhase`), readable at any time without blocking (:meth:`BootMaster.statuses`):

1. **waiting for boot-up**: the drive is probed by SDO (device type 0x1000) up to
   ``can.boot_retries`` times, ``can.boot_retry_interval_s`` apart. A drive that does not answer
   stays in this phase, however long, until its boot-up message or a heartbeat arrives; then it
   is probed again. (It is already up at daemon start in the common case: the probe finds it.)
2. **configuring (k of n objects)**: :func:`~supervisor.actuation.drive_setup.configure_drive`:
   identity, every write read back, unused PDOs disabled, NMT start; all of it within
   ``can.boot_time_limit_s``, else refused.
3. **configured**, or **refused** with the reason (one line naming node and object).

A boot-up message in any phase means the drive has lost its configuration (it keeps its
dictionary in RAM): its boot starts over. The tick's edge (:class:`~supervisor.actuation.drive_bus.DriveBus`)
also notices a configured drive that reboots (boot-up, a pre-operational heartbeat, a heartbeat
that stops and comes back), latches, and calls :meth:`BootMaster.restart`; it powers a drive
only while its phase is *configured* in a generation newer than the reboot it saw.

Nothing here blocks the tick: the tick reads a snapshot under a lock that no SDO transfer holds.
The threads end with :meth:`BootMaster.close` (a transfer in flight ends by its SDO timeout).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import TYPE_CHECKING

from supervisor.actuation import canopen_frames as co
from supervisor.actuation.drive_setup import (
    BootHooks,
    BootPhaseView,
    DeadManKind,
    DriveConfigured,
    Sdo,
    SetupReport,
    configure_drive,
    load_od,
    static_errors,
)
from supervisor.config.can import CanConfig
from supervisor.config.drives import DriveSetup
from supervisor.errors import BootInterruptedError, BusOpenError, DriveConfigError, DriveSilentError
from supervisor.log_limit import LogLimiter, suffix

if TYPE_CHECKING:
    import can
    import canopen

logger = logging.getLogger(__name__)

JOIN_TIMEOUT_S = 0.5  # close() waits this long per thread (a transfer in flight ends on its own)
REBOOTED = "sent a boot-up message (it rebooted)"


class BootPhase(StrEnum):
    WAITING = "waiting for boot-up"
    CONFIGURING = "configuring"
    CONFIGURED = "configured"
    REFUSED = "refused"


@dataclass(frozen=True, slots=True)
class BootStatus:
    """One drive's boot phase. ``generation`` counts its configurations (each reboot adds one);
    ``settled``: the boot process is not probing or configuring right now."""

    side: str
    node_id: int
    phase: BootPhase
    reason: str = ""  # where the phase stands (probing try k of n, ...)
    cause: str = ""  # why this boot runs, what the drive did ("sent a boot-up message ...")
    done: int = 0
    total: int = 0
    generation: int = 0
    configured_wall: float = 0.0  # wall-clock time (as frames are stamped) of the last configuration
    settled: bool = False
    configured: DriveConfigured | None = None
    refused: DriveConfigError | None = None

    def describe(self) -> str:
        if self.phase == BootPhase.CONFIGURING:
            return f"configuring ({self.done} of {self.total} objects)" if self.total else "configuring"
        if self.phase == BootPhase.REFUSED:
            return f"refused: {self.refused}"
        if self.phase == BootPhase.WAITING:
            return f"waiting for boot-up ({self.reason})" if self.reason else "waiting for boot-up"
        return "configured"


class DriveBoot:
    """One drive's boot process on its own thread (see the module docstring)."""

    def __init__(
        self,
        network: canopen.Network,
        cfg: CanConfig,
        *,
        side: str,
        node_id: int,
        setup: DriveSetup,
        max_speed: tuple[float, float],
        send_nmt: Callable[[co.Frame], None],
        revive: Callable[[], None] = lambda: None,
    ) -> None:
        self._network = network
        self._revive = revive
        self._cfg = cfg
        self._setup = setup
        self._max_speed = max_speed
        self._send_nmt = send_nmt
        self.side = side
        self.node_id = node_id
        self._lock = threading.Lock()
        self._status = BootStatus(side, node_id, BootPhase.WAITING, "not probed yet")
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._restart: str | None = None  # why the next attempt runs (set with _wake)
        self._thread = threading.Thread(target=self._run, name=f"boot-node-{node_id}", daemon=True)
        network.subscribe(co.HEARTBEAT_COB_BASE + node_id, self._on_heartbeat)

    # --- any thread -----------------------------------------------------------------------
    def status(self) -> BootStatus:
        with self._lock:
            return self._status

    def restart(self, reason: str, *, always: bool = False) -> None:
        """Boot this drive again (it rebooted). Without ``always`` only a settled, configured
        drive is restarted: one that is being configured already has the newest state."""
        with self._lock:
            phase, settled = self._status.phase, self._status.settled
            if not always and (phase != BootPhase.CONFIGURED or not settled):
                return
            self._restart = reason
        self._wake.set()

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()

    def join(self) -> None:
        if self._thread.is_alive():
            self._thread.join(JOIN_TIMEOUT_S)

    # --- canopen's notifier thread --------------------------------------------------------
    def _on_heartbeat(self, _cob_id: int, data: bytearray, _timestamp: float) -> None:
        if len(data) != 1:
            return
        if data[0] & 0x7F == co.NmtState.BOOT_UP:
            self.restart(REBOOTED, always=True)
        elif self.status().phase == BootPhase.WAITING and self.status().settled:
            self.restart("sent its heartbeat", always=True)  # it is there after all: probe it now

    # --- the boot thread ------------------------------------------------------------------
    def _set(self, **changes: object) -> None:
        with self._lock:
            before = self._status
            self._status = replace(before, **changes)  # type: ignore[arg-type]
            after = self._status
        if (before.phase, before.settled) != (after.phase, after.settled):
            log = logger.error if after.phase == BootPhase.REFUSED else logger.info
            log("drive_config: %s drive (node %d): %s", self.side, self.node_id, after.describe())

    def _check(self, deadline: float) -> Callable[[], None]:
        def check() -> None:
            if self._stop.is_set():
                raise BootInterruptedError("stopping")
            with self._lock:
                again = self._restart
            if again is not None:
                raise BootInterruptedError(again)
            if time.monotonic() > deadline:
                status = self.status()
                raise DriveConfigError(
                    self.node_id,
                    f"boot not completed within can.boot_time_limit_s {self._cfg.boot_time_limit_s} s "
                    f"({status.done} of {status.total} objects)",
                )

        return check

    def _run(self) -> None:
        import can  # noqa: PLC0415

        reason = ""
        while not self._stop.is_set():
            try:
                self._attempt(reason)
            except (can.CanError, BusOpenError) as exc:  # the bus failed, not the drive: again later
                interval = self._cfg.boot_retry_interval_s
                self._set(phase=BootPhase.WAITING, reason=f"the bus failed ({exc}); probing again every "
                          f"{interval:g} s", settled=True, configured=None, done=0, total=0)  # fmt: skip
                self._wake.wait(interval)
                self._wake.clear()
                with self._lock:
                    reason, self._restart = self._restart or reason, None
                continue
            except Exception as exc:  # a bug or an answer nothing above foresaw: refuse, never die
                logger.exception("drive_config: %s drive (node %d): boot failed", self.side, self.node_id)
                error = DriveConfigError(self.node_id, f"boot failed: {exc!r}")
                self._set(phase=BootPhase.REFUSED, refused=error, settled=True, configured=None)
            self._wake.wait()
            self._wake.clear()
            with self._lock:
                reason, self._restart = self._restart or "", None

    def _probe(self, reason: str) -> bool:
        """Up to ``boot_retries`` device type reads; True once the drive answers."""
        import canopen  # noqa: PLC0415

        retries = self._cfg.boot_retries
        for attempt in range(1, retries + 1):
            if self._stop.is_set():
                return False
            self._set(phase=BootPhase.WAITING, reason=f"probing 0x1000, try {attempt} of {retries}",
                      cause=reason, settled=False, done=0, total=0)  # fmt: skip
            node = canopen.RemoteNode(self.node_id, load_od(self._setup, self.node_id))
            self._network.add_node(node)
            node.sdo.RESPONSE_TIMEOUT = self._cfg.sdo_timeout_s
            node.sdo.MAX_RETRIES = 1  # one try (canopen counts tries; 0 would retry forever)
            try:
                Sdo(node, node.object_dictionary).read(0x1000, 0, "device type")
                return True
            except DriveSilentError:
                pass
            except DriveConfigError:
                return True  # it answered (oddly): the configuration says what is wrong
            finally:
                self._network.nodes.pop(self.node_id, None)
            if attempt < retries and self._wake.wait(self._cfg.boot_retry_interval_s):
                with self._lock:
                    if self._restart is not None:  # a boot-up message or a heartbeat: probe now
                        reason, self._restart = self._restart, None
                self._wake.clear()
        self._set(
            reason=f"no answer to 0x1000 in {retries} tries; configured when its boot-up message "
            "or heartbeat arrives",
            settled=True,
        )
        return False

    def _attempt(self, reason: str) -> None:
        self._revive()  # a link that went down and came back left the network deaf
        try:  # what the EDS and the config say refuses a drive before any traffic, answering or not
            errors = static_errors(self._cfg, self._setup, self.node_id, load_od(self._setup, self.node_id))
            if errors:
                raise DriveConfigError(self.node_id, errors[0])
        except DriveConfigError as exc:
            self._set(phase=BootPhase.REFUSED, refused=exc, settled=True, configured=None)
            return
        if not self._probe(reason):
            return
        deadline = time.monotonic() + self._cfg.boot_time_limit_s
        self._set(phase=BootPhase.CONFIGURING, reason="", settled=False, done=0, total=0)
        hooks = BootHooks(
            progress=lambda done, total: self._set(done=done, total=total),
            check=self._check(deadline),
            send_nmt=self._send_nmt,
        )
        try:
            done = configure_drive(
                self._network, self._cfg, side=self.side, node_id=self.node_id, setup=self._setup,
                max_speed=self._max_speed, hooks=hooks,
            )  # fmt: skip
        except BootInterruptedError:
            self._wake.set()  # again at once, with the reason restart() left
            return
        except DriveConfigError as exc:
            self._set(phase=BootPhase.REFUSED, refused=exc, settled=True, configured=None)
            return
        generation = self.status().generation + 1
        self._set(phase=BootPhase.CONFIGURED, configured=done, refused=None, settled=True,
                  generation=generation, reason="", cause="", configured_wall=time.time())  # fmt: skip
        logger.info(
            "drive_config: %s configured by SDO in %.0f ms (%d objects written and read back)",
            done.describe(), done.boot_s * 1000.0, len(done.values),
        )  # fmt: skip
        if done.dead_man.kind == DeadManKind.NONE:
            logger.warning(
                "drive_config: %s drive (node %d) has no dead-man of its own; powered only because "
                "the config declares external_stop_chain: true (something outside this software "
                "must stop it when the supervisor dies)",
                self.side, self.node_id,
            )  # fmt: skip


def _receive_error_listener() -> can.Listener:
    """A listener that tells canopen's notifier a receive error is handled: the thread ends
    without a traceback on stderr (once a second while a link is down), the error is logged
    through a limiter, and the notifier keeps it for :meth:`BootMaster._revive`."""
    import can  # noqa: PLC0415

    limiter = LogLimiter(burst=3, gap_s=60.0)

    class ReceiveErrors(can.Listener):
        def on_message_received(self, msg: can.Message) -> None:
            pass

        def on_error(self, exc: Exception) -> None:
            left_out = limiter.admit("receive", time.monotonic())
            if left_out is not None:
                logger.warning("drive_config: the boot's bus stopped receiving: %s%s", exc, suffix(left_out))

    return ReceiveErrors()


class BootMaster:
    """Both drives' boot processes on one bus of their own (see the module docstring)."""

    def __init__(
        self,
        cfg: CanConfig,
        max_speed: tuple[float, float],
        open_bus: Callable[[], can.BusABC],
        *,
        on_nmt: Callable[[co.Frame], None] = lambda _frame: None,
    ) -> None:
        """``on_nmt`` is told each NMT command just before it is sent (the tick's edge takes it
        for its own, not a foreign master's). A bus that cannot be opened propagates."""
        import canopen  # noqa: PLC0415

        self._open_bus = open_bus
        self._network = canopen.Network(open_bus())
        self._network.NOTIFIER_CYCLE = 0.1  # so that disconnect() does not wait a second for the thread
        self._network.listeners.append(_receive_error_listener())  # type: ignore[arg-type]  # any Listener
        self._network.connect()
        self._on_nmt = on_nmt
        self._nmt_lock = threading.Lock()
        self._revive_lock = threading.Lock()
        self.drives = tuple(
            DriveBoot(
                self._network,
                cfg,
                side=side,
                node_id=node_id,
                setup=setup,
                max_speed=max_speed,
                send_nmt=self._send_nmt,
                revive=self._revive,
            )
            for side, node_id, setup in (
                ("left", cfg.left_node_id, cfg.left_drive),
                ("right", cfg.right_node_id, cfg.right_drive),
            )
        )
        self._by_node = {d.node_id: d for d in self.drives}
        self._closed = False
        for drive in self.drives:
            drive.start()

    def _send_nmt(self, frame: co.Frame) -> None:
        with self._nmt_lock:
            self._on_nmt(frame)
            self._network.send_message(frame.arbitration_id, frame.data)

    def _forget_receive_error(self) -> bool:
        """True when canopen's notifier thread has ended on a receive error (e.g. "Network is
        down" while the link was down); the error is dropped, since canopen re-raises it on every
        send and in ``disconnect()`` from then on."""
        notifier = self._network.notifier
        if notifier is None or notifier.exception is None:
            return False
        notifier.exception = None
        return True

    def _revive(self) -> None:
        """Before a boot attempt: a network whose notifier ended gets a new bus and notifier
        (its subscriptions stay), so a drive can be configured again once the link is back. A
        bus that cannot be opened propagates: the drive waits and the next attempt tries again."""
        with self._revive_lock:
            if self._network.bus is not None and not self._forget_receive_error():
                return
            logger.debug("drive_config: opening the boot's bus again")
            if self._network.bus is not None:
                self._network.disconnect()
            self._network.bus = self._open_bus()
            self._network.connect()

    def statuses(self) -> tuple[BootStatus, ...]:
        return tuple(d.status() for d in self.drives)

    def status(self, node_id: int) -> BootStatus:
        return self._by_node[node_id].status()

    def restart(self, node_id: int, reason: str) -> None:
        self._by_node[node_id].restart(reason)

    def wait_settled(self, timeout_s: float, poll_s: float = 0.01) -> bool:
        """Block until no drive is being probed or configured (set-up path); False on timeout."""
        end = time.monotonic() + timeout_s
        while not all(s.settled for s in self.statuses()):
            if time.monotonic() >= end:
                return False
            time.sleep(poll_s)
        return True

    def report(self) -> SetupReport:
        statuses = self.statuses()
        configured = [s.configured for s in statuses if s.phase == BootPhase.CONFIGURED]
        refused = [s.refused for s in statuses if s.phase == BootPhase.REFUSED]
        return SetupReport(
            phases=tuple(
                BootPhaseView(s.side, s.node_id, s.phase.value, s.describe(), s.generation, s.cause)
                for s in statuses
            ),
            configured=tuple(c for c in configured if c is not None),
            refused=tuple(r for r in refused if r is not None),
            waiting=tuple(
                (s.side, s.node_id, s.describe())
                for s in statuses
                if s.phase in (BootPhase.WAITING, BootPhase.CONFIGURING)
            ),
        )

    def close(self) -> None:
        """Stop the boot threads and the network (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for drive in self.drives:
            drive.stop()
        for drive in self.drives:
            drive.join()
        self._forget_receive_error()  # else disconnect() raises it
        self._network.disconnect()


def settle_time_s(cfg: CanConfig) -> float:
    """How long a first boot of both drives may take until every drive has settled: the probes
    of a silent drive, then a whole configuration (start-up waits at most this)."""
    sdo = cfg.sdo_timeout_s * 2  # canopen tries a transfer twice (MAX_RETRIES = 2)
    probes = cfg.boot_retries * cfg.sdo_timeout_s + (cfg.boot_retries - 1) * cfg.boot_retry_interval_s
    return probes + cfg.boot_time_limit_s + sdo


def configure_drives(
    cfg: CanConfig, max_speed: tuple[float, float], open_bus: Callable[[], can.BusABC]
) -> SetupReport:
    """Boot both drives once, wait until they have settled, stop (tools and tests: no reboots)."""
    master = BootMaster(cfg, max_speed, open_bus)
    try:
        master.wait_settled(settle_time_s(cfg))
        return master.report()
    finally:
        master.close()
