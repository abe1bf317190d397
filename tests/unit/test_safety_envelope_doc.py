"""``docs/safety-envelope.md`` works the default config and the ADI drive through by hand: the
tables it shows are what the envelope module computes, and its arithmetic is the module's."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from hil.devices import ADI_FIRMWARE_EDS, ADI_PRODUCT_CODE, ADI_VENDOR_ID, device_eds
from supervisor.config.schema import SupervisorConfig
from supervisor.daemon.config_checks import envelope_of

DOC = Path(__file__).resolve().parents[2] / "docs" / "safety-envelope.md"


def documented(name: str) -> list[str]:
    """The fenced block after ``<!-- envelope: NAME -->`` in the doc."""
    match = re.search(rf"<!-- envelope: {name} -->\n```text\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)
    assert match, f"no envelope block {name!r} in {DOC}"
    return match.group(1).splitlines()


def adi_config() -> SupervisorConfig:
    eds = device_eds(ADI_FIRMWARE_EDS)
    if isinstance(eds, str):
        pytest.skip(eds)
    cfg = SupervisorConfig()
    drive = cfg.can.left_drive.model_copy(update={
        "eds": eds, "vendor_id": ADI_VENDOR_ID, "product_code": ADI_PRODUCT_CODE,
        "consumer_heartbeat_ms": 0, "external_stop_chain": True,
    })  # fmt: skip
    can = cfg.can.model_copy(update={"left_drive": drive, "right_drive": drive})
    return cfg.model_copy(update={"can": can})


def test_the_default_table_in_the_doc_is_what_the_module_computes() -> None:
    assert documented("default") == envelope_of(SupervisorConfig()).table()


def test_the_adi_table_in_the_doc_is_what_the_module_computes() -> None:
    assert documented("adi") == envelope_of(adi_config()).table()


def test_the_hand_arithmetic_of_example_1() -> None:
    env = envelope_of(SupervisorConfig())
    v, a_qs, a_c = 0.5, 1.5, 0.5
    expected = {  # hazard: (time, distance) as the doc works them
        "estop_gesture": (0.2 + 3 / 30 + 0.02, v * (0.2 + 3 / 30 + 0.02)),
        "quick_stop": (0.005 + 0.1 + v / a_qs, v * 0.105 + v * v / (2 * a_qs)),
        "controlled_stop": (0.3 + 0.025 + v / a_c, v * 0.325 + v * v / (2 * a_c)),
        "supervisor_death": (0.25 + v / a_qs, v * 0.25 + v * v / (2 * a_qs)),
        "stale_evidence": (0.5 + 0.025 + v / a_qs, v * 0.525 + v * v / (2 * a_qs)),
        "separation": (0.225 + 1.0, 1.6 * 1.225 + 0.1125 + 0.25 + 1.12),
    }
    for name, (time, distance) in expected.items():
        hazard = env.hazard(name)
        assert (hazard.time_s, hazard.distance_m) == pytest.approx((time, distance), rel=1e-6), name
