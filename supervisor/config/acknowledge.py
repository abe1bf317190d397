"""``acknowledge:`` section: settings against the safety design, each with why it is safe here.

:mod:`supervisor.config.safety_design` refuses a config that turns off what the design relies
on, unless its acknowledgement here says what covers it instead; ``check-config`` prints each one
in force.
"""

from __future__ import annotations

from pydantic import Field

from supervisor.config.base import StrictModel


class Acknowledgements(StrictModel):
    """``acknowledge:`` settings against the safety design, each with why it is safe here."""

    no_person_detection: str | None = Field(
        default=None, min_length=10, max_length=400,
        description="Required with perception.pose.enabled: false (no person detection, so no "
        "protective zone): say what detects people instead, e.g. a safety laser scanner wired "
        "to the drives' safe torque off. check-config prints it.",
    )  # fmt: skip
    long_watchdogs: str | None = Field(
        default=None, min_length=10, max_length=400,
        description="Permits watchdog timeouts beyond their safety bounds (1 s; quick-stop "
        "confirmation 0.5 s), e.g. for a test rig in an emulator that runs 15x slower. Say why; "
        "check-config prints it. Never on a robot that carries people's safety.",
    )  # fmt: skip
