"""``can:`` section: the bus, the two CiA 402 wheel drives, the supervisor's own frames, the base.

Identifiers are 11-bit CAN ids. The CANopen COB-IDs a drive uses follow from its node id
(predefined connection set: EMCY 0x80+n, TPDO1..4 0x180/0x280/0x380/0x480+n, RPDO1..4
0x200/0x300/0x400/0x500+n, SDO 0x580+n / 0x600+n, heartbeat 0x700+n); the validator checks that
the supervisor's frame ids collide with none of them, nor with NMT (0x000) and SYNC (0x080).
"""

from __future__ import annotations

from enum import StrEnum

from pydantic import Field, model_validator

from supervisor.config.base import StrictModel
from supervisor.config.drives import DriveSetup, MotionLimits

MAX_STD_ID = 0x7FF


class BusLogFormat(StrEnum):
    """File formats python-can writes for the optional bus recording."""

    CANDUMP = "candump"  # canutils ``candump -L`` text (.log)
    ASC = "asc"  # Vector ASCII (.asc)


def canopen_cob_ids(node_id: int) -> dict[str, int]:
    """COB-IDs of the predefined connection set that one CANopen node occupies."""
    return {
        "emcy": 0x080 + node_id,
        "tpdo1": 0x180 + node_id,
        "rpdo1": 0x200 + node_id,
        "tpdo2": 0x280 + node_id,
        "rpdo2": 0x300 + node_id,
        "tpdo3": 0x380 + node_id,
        "rpdo3": 0x400 + node_id,
        "tpdo4": 0x480 + node_id,
        "rpdo4": 0x500 + node_id,
        "sdo_tx": 0x580 + node_id,
        "sdo_rx": 0x600 + node_id,
        "heartbeat": 0x700 + node_id,
    }


class CanConfig(StrictModel):
    """``can:`` section."""

    interface: str = Field(
        default="socketcan",
        min_length=1,
        max_length=40,
        description="python-can interface name: socketcan on the robot, virtual for in-process tests.",
    )
    channel: str = Field(
        default="vcan0", min_length=1, max_length=64, description="python-can channel, e.g. can0 or vcan0."
    )
    bitrate: int = Field(
        default=500_000,
        ge=10_000,
        le=1_000_000,
        description="Bit rate in bit/s (used by interfaces that set it; SocketCAN takes it from ip link).",
    )
    left_node_id: int = Field(default=1, ge=1, le=127, description="CANopen node id of the left wheel drive.")
    right_node_id: int = Field(
        default=2, ge=1, le=127, description="CANopen node id of the right wheel drive."
    )
    left_drive: DriveSetup = Field(
        default_factory=DriveSetup,
        description="Boot configuration of the left drive (EDS, identity, dead-man).",
    )
    right_drive: DriveSetup = Field(
        default_factory=DriveSetup,
        description="Boot configuration of the right drive (EDS, identity, dead-man).",
    )
    supervisor_node_id: int = Field(
        default=127, ge=1, le=127,
        description="CANopen node id of the supervisor: its NMT heartbeat is 0x700 + this id, the one "
        "the drives' consumer heartbeat (0x1016) watches.",
    )  # fmt: skip
    nmt_heartbeat_period_s: float = Field(
        default=0.05, ge=0.01, le=1.0,
        description="Period of the supervisor's NMT heartbeat (operational); must be well under every "
        "drive's consumer_heartbeat_ms.",
    )  # fmt: skip
    sdo_timeout_s: float = Field(
        default=1.0, ge=0.05, le=30.0,
        description="Boot configuration: an SDO transfer that gets no answer this long refuses the drive.",
    )  # fmt: skip
    boot_time_limit_s: float = Field(
        default=10.0, ge=0.5, le=300.0,
        description="Boot of one drive (CiA 302 boot slave): once it answers, its whole configuration "
        "(identity, every write read back, start) must be done within this time, else it is refused "
        "(drive_config). Per drive, on its own thread: the control loop never waits for it.",
    )  # fmt: skip
    boot_retries: int = Field(
        default=3, ge=1, le=100,
        description="A drive that does not answer the device type probe (0x1000) is probed this often, "
        "boot_retry_interval_s apart; after that it stays 'waiting for boot-up' (latched) until its "
        "boot-up message or heartbeat arrives, and is then configured.",
    )  # fmt: skip
    boot_retry_interval_s: float = Field(
        default=1.0, ge=0.05, le=60.0, description="Time between two device type probes of a silent drive."
    )
    limits: MotionLimits = Field(
        default_factory=MotionLimits, description="Acceleration limits between the core and the drives."
    )
    estop_frame_id: int = Field(
        default=0x010,
        ge=0x001,
        le=MAX_STD_ID,
        description="11-bit id of the supervisor's EStop frame (low id: wins arbitration).",
    )
    heartbeat_frame_id: int = Field(
        default=0x110, ge=0x001, le=MAX_STD_ID, description="11-bit id of the SupervisorHeartbeat frame."
    )
    reset_panel_frame_id: int = Field(
        default=0x120,
        ge=0x001,
        le=MAX_STD_ID,
        description="11-bit id of the operator panel's ResetRequest; the same payload on another id "
        "is refused.",
    )
    reset_release_timeout_s: float = Field(
        default=0.5,
        ge=0.05,
        le=10.0,
        description="The reset button counts as released when no pressed ResetRequest came for this long "
        "(a panel that sends only while pressed); the next press is a new rising edge.",
    )
    supervisor_heartbeat_period_s: float = Field(
        default=0.05,
        ge=0.01,
        le=1.0,
        description="Period of the SupervisorHeartbeat; must be shorter than the drives' watchdog (200 ms).",
    )
    estop_repeat_period_s: float = Field(
        default=0.1, ge=0.01, le=2.0, description="The EStop frame is repeated at this period while latched."
    )
    drive_heartbeat_timeout_s: float = Field(
        default=0.35,
        ge=0.05,
        le=10.0,
        description="A drive whose CANopen heartbeat is older than this is lost (drive_heartbeat_lost).",
    )
    drive_feedback_timeout_s: float = Field(
        default=0.2,
        ge=0.02,
        le=10.0,
        description="A drive whose statusword TPDO is older than this cannot confirm anything "
        "(drive_heartbeat_lost); a stop is over once no statusword said 'operation enabled' or "
        "'quick stop active' for this long (a drive flickering back is judged in the same stop).",
    )
    quick_stop_confirm_timeout_s: float = Field(
        default=0.1,
        ge=0.01,
        le=5.0,
        description="After a quick stop the statusword must leave 'operation enabled' within this time, "
        "else drive_fault.",
    )
    stop_timeout_s: float = Field(
        default=2.0,
        ge=0.1,
        le=30.0,
        description="A quick-stopped drive must be at standstill and disabled within this time, "
        "else drive_fault.",
    )
    enable_timeout_s: float = Field(
        default=0.5,
        ge=0.05,
        le=10.0,
        description="Power-up (shutdown, switch on, enable operation) must complete within this time, "
        "else drive_fault.",
    )
    fault_reset_retry_s: float = Field(
        default=1.0,
        ge=0.1,
        le=60.0,
        description="While latched in e-stop, a faulted drive gets a fault-reset controlword once its "
        "fault has stood this long (so it is reported first), then at most this often (the latch, "
        "not the drive, decides when motion may resume).",
    )
    nmt_start_retry_s: float = Field(
        default=0.5,
        ge=0.05,
        le=60.0,
        description="A drive that reports a non-operational NMT state gets NMT start at most this often.",
    )
    standstill_counts_per_s: int = Field(
        default=50,
        ge=0,
        le=1_000_000,
        description="|velocity actual| at or below this (encoder counts/s) counts as standstill.",
    )
    wheel_radius_m: float = Field(default=0.08, gt=0.0, le=2.0, description="Wheel radius in metres.")
    track_width_m: float = Field(
        default=0.40, gt=0.0, le=10.0, description="Distance between the wheel contact points in metres."
    )
    gear_ratio: float = Field(default=10.0, gt=0.0, le=1000.0, description="Motor turns per wheel turn.")
    counts_per_turn: int = Field(
        default=4096,
        ge=1,
        le=1 << 24,
        description="Encoder counts per motor turn (units of 0x6064/0x606C/0x60FF).",
    )
    right_inverted: bool = Field(
        default=False,
        description="The right motor is mounted mirrored: positive motor velocity drives that wheel "
        "backwards.",
    )
    bus_log: str | None = Field(
        default=None, description="Record every frame sent and received to this file; null: no recording."
    )
    bus_log_format: BusLogFormat = Field(
        default=BusLogFormat.CANDUMP, description="Format of bus_log: candump (.log) or asc (Vector ASCII)."
    )

    @model_validator(mode="after")
    def _ids_unique(self) -> CanConfig:
        if self.left_node_id == self.right_node_id:
            raise ValueError(f"left_node_id and right_node_id must differ (both {self.left_node_id})")
        supervisor_ids = {
            "estop_frame_id": self.estop_frame_id,
            "heartbeat_frame_id": self.heartbeat_frame_id,
            "reset_panel_frame_id": self.reset_panel_frame_id,
        }
        seen: dict[int, str] = {}
        for name, cob_id in supervisor_ids.items():
            if cob_id in seen:
                raise ValueError(f"{name} 0x{cob_id:03X} is the same id as {seen[cob_id]}")
            seen[cob_id] = name
        reserved = {0x000: "NMT", 0x080: "SYNC", 0x100: "TIME"}
        for side, node_id in (("left", self.left_node_id), ("right", self.right_node_id)):
            for obj, cob_id in canopen_cob_ids(node_id).items():
                reserved[cob_id] = f"{obj} of the {side} drive (node {node_id})"
        reserved[0x700 + self.supervisor_node_id] = "NMT heartbeat of the supervisor"
        for name, cob_id in supervisor_ids.items():
            if cob_id in reserved:
                raise ValueError(f"{name} 0x{cob_id:03X} collides with CANopen {reserved[cob_id]}")
        if self.supervisor_node_id in (self.left_node_id, self.right_node_id):
            raise ValueError(f"supervisor_node_id {self.supervisor_node_id} is a drive's node id")
        if self.drive_heartbeat_timeout_s <= self.supervisor_heartbeat_period_s:
            raise ValueError(
                f"drive_heartbeat_timeout_s ({self.drive_heartbeat_timeout_s}) must be longer than "
                f"supervisor_heartbeat_period_s ({self.supervisor_heartbeat_period_s})"
            )
        if self.stop_timeout_s <= self.quick_stop_confirm_timeout_s:
            raise ValueError(
                f"stop_timeout_s ({self.stop_timeout_s}) must be longer than "
                f"quick_stop_confirm_timeout_s ({self.quick_stop_confirm_timeout_s})"
            )
        for side, setup in (("left", self.left_drive), ("right", self.right_drive)):
            if 0 < setup.consumer_heartbeat_ms < 2000 * self.nmt_heartbeat_period_s:
                raise ValueError(
                    f"{side}_drive.consumer_heartbeat_ms ({setup.consumer_heartbeat_ms}) must be at least "
                    f"twice nmt_heartbeat_period_s ({self.nmt_heartbeat_period_s} s)"
                )
            if setup.producer_heartbeat_ms >= 1000 * self.drive_heartbeat_timeout_s:
                raise ValueError(
                    f"{side}_drive.producer_heartbeat_ms ({setup.producer_heartbeat_ms}) must be shorter "
                    f"than drive_heartbeat_timeout_s ({self.drive_heartbeat_timeout_s} s)"
                )
            if setup.tpdo_event_timer_ms >= 1000 * self.drive_feedback_timeout_s:
                raise ValueError(
                    f"{side}_drive.tpdo_event_timer_ms ({setup.tpdo_event_timer_ms}) must be shorter "
                    f"than drive_feedback_timeout_s ({self.drive_feedback_timeout_s} s)"
                )
        return self
