"""Per-drive boot configuration and the base's acceleration limits (parts of the ``can:`` section).

:class:`DriveSetup` says what the supervisor writes into one CiA 402 drive by SDO before the
control loop starts (:mod:`supervisor.actuation.drive_setup`) and what it expects to find there.
:class:`MotionLimits` are the acceleration limits of the base: the limiter between the core and
the drives (:mod:`supervisor.actuation.accel_limit`) and the drives' own ramps (0x6083, 0x6084,
0x6085) both follow from them.
"""

from __future__ import annotations

from pydantic import Field

from supervisor.config.base import StrictModel

PROJECT_VENDOR_ID = 0x00000000  # no CiA vendor id: a development device
PROJECT_PRODUCT_CODE = 0x00000402


class DriveSetup(StrictModel):
    """One drive: its EDS, its identity and the dead-man the supervisor configures in it."""

    eds: str | None = Field(
        default=None,
        description="EDS file of this drive (CiA 306); null: config/cia402_drive.eds, the project's "
        "simulated drive. A relative path is taken from the working directory.",
    )
    vendor_id: int = Field(
        default=PROJECT_VENDOR_ID, ge=0, le=0xFFFFFFFF,
        description="Expected 0x1018:01 vendor id; another value refuses the drive (drive_config).",
    )  # fmt: skip
    product_code: int = Field(
        default=PROJECT_PRODUCT_CODE, ge=0, le=0xFFFFFFFF,
        description="Expected 0x1018:02 product code; another value refuses the drive (drive_config).",
    )  # fmt: skip
    producer_heartbeat_ms: int = Field(
        default=100, ge=10, le=10_000,
        description="0x1017 written at boot: the drive's own heartbeat period (must be well under "
        "can.drive_heartbeat_timeout_s).",
    )  # fmt: skip
    consumer_heartbeat_ms: int = Field(
        default=250, ge=0, le=60_000,
        description="0x1016:01 written at boot: the drive stops (0x6007 = quick stop) when the "
        "supervisor's NMT heartbeat is missing this long. 0: not configured. Needs 0x1016 in the EDS.",
    )  # fmt: skip
    rpdo_deadline_ms: int = Field(
        default=0, ge=0, le=60_000,
        description="0x1400:05 written at boot: the drive's receive deadline for the command RPDO. "
        "0: not configured. Set it only if the drive's firmware monitors it (the EDS cannot say).",
    )  # fmt: skip
    tpdo_event_timer_ms: int = Field(
        default=20, ge=1, le=10_000,
        description="0x1800:05 / 0x1801:05 written at boot: the drive sends its status TPDOs at least "
        "this often (must be well under can.drive_feedback_timeout_s).",
    )  # fmt: skip
    external_stop_chain: bool = Field(
        default=False,
        description="true declares that something outside this software stops this drive when the "
        "supervisor dies (e.g. safe torque off wired to a hardware e-stop). Required to power a drive "
        "that has no dead-man of its own (no consumer heartbeat, no RPDO deadline); printed at start-up.",
    )


class MotionLimits(StrictModel):
    """Acceleration limits of the base (m/s², rad/s²), applied between the core and the drives."""

    max_linear_acceleration_mps2: float = Field(
        default=0.5, gt=0.0, le=20.0,
        description="The linear speed demand changes at most this fast from tick to tick (speeding up).",
    )  # fmt: skip
    max_angular_acceleration_radps2: float = Field(
        default=2.0, gt=0.0, le=50.0,
        description="The angular speed demand changes at most this fast from tick to tick.",
    )  # fmt: skip
    stop_deceleration_mps2: float = Field(
        default=0.5, gt=0.0, le=20.0,
        description="Controlled stop (STOP, leaving a motion): the demand ramps to zero this fast; "
        "also the drives' profile deceleration 0x6084.",
    )  # fmt: skip
    quick_stop_deceleration_mps2: float = Field(
        default=1.5, gt=0.0, le=50.0,
        description="Quick stop (ESTOP, every fault): the drives' quick stop deceleration 0x6085. "
        "proximity.separation.robot_deceleration_mps2 may not exceed it.",
    )  # fmt: skip
