"""An ESTOP from full speed brakes at least as hard as the protective distance assumes (ADI model).

The ADI AGV controller has no quick stop deceleration 0x6085: its quick stop ramps with the
profile deceleration 0x6084. The boot configuration writes the quick stop deceleration there
(:func:`supervisor.actuation.drive_setup.quick_stop_object`); this test measures what the drive
then does, from its own velocity, with the whole loop on the ``virtual`` bus.
"""

from __future__ import annotations

import pytest

from hil.devices import ADI_FIRMWARE_EDS, ADI_PRODUCT_CODE, ADI_VENDOR_ID, device_eds
from supervisor.actuation.cia402 import DriveState
from supervisor.actuation.kinematics import BaseGeometry
from supervisor.actuation.simulated_drive import Profile
from supervisor.vocabulary import Direction, Fault, Gesture, HandEvidence, State

from .harness import StaticSource, build_harness

POINT_N = HandEvidence(Gesture.POINTING, 0.95, Direction.N)
OPEN_PALM = HandEvidence(Gesture.OPEN_PALM, 0.95)  # bound to estop in the default config


def test_an_estop_on_the_adi_model_brakes_at_least_as_hard_as_the_protective_distance_uses() -> None:
    eds = device_eds(ADI_FIRMWARE_EDS)
    if isinstance(eds, str):
        pytest.skip(eds)
    drive = {"eds": str(eds), "vendor_id": ADI_VENDOR_ID, "product_code": ADI_PRODUCT_CODE,
             "consumer_heartbeat_ms": 0, "external_stop_chain": True}  # fmt: skip
    source = StaticSource()
    h = build_harness(
        source,
        overrides={"can": {"left_drive": drive, "right_drive": drive}},
        sim_options={"profile": Profile.ADI_AGV, "eds": eds},
        boot=True,
    )
    try:
        h.run_until(lambda r: not (r.inputs.faults & {Fault.DRIVE_HEARTBEAT_LOST}))
        source.reset_next = True
        h.run_until(lambda r: r.result.state is State.IDLE)
        source.hand = POINT_N
        h.run_until(lambda r: r.result.state is State.EXECUTING)
        cruise: list[float] = []

        def at_full_speed(_record: object) -> bool:
            cruise.append(h.sims[0].velocity)
            return len(cruise) > 3 and cruise[-1] > 0 and cruise[-1] == cruise[-2] == cruise[-3]

        h.run_until(at_full_speed)
        source.hand = OPEN_PALM
        samples: list[tuple[float, float]] = []  # (t, velocity) while the quick stop ramps

        def stopped(_record: object) -> bool:
            sim = h.sims[0]
            if sim.state is DriveState.QUICK_STOP_ACTIVE or (samples and sim.velocity == 0.0):
                samples.append((h.clock.t, sim.velocity))
            return bool(samples) and sim.velocity == 0.0

        h.run_until(stopped)
        geometry = BaseGeometry.from_config(h.cfg.can)
        moving = [s for s in samples if s[1] > 0]
        (t0, v0), (t1, v1) = moving[0], moving[-1]
        measured = (v0 - v1) / (t1 - t0) / geometry.counts_per_metre
        assumed = h.cfg.proximity.separation.robot_deceleration_mps2
        print(
            f"ADI model, ESTOP from {cruise[-1] / geometry.counts_per_metre:.2f} m/s: measured "
            f"{measured:.2f} m/s² (quick stop deceleration {h.cfg.can.limits.quick_stop_deceleration_mps2} "
            f"m/s², the protective distance assumes {assumed} m/s²)"
        )
        assert len(moving) >= 3  # a ramp, not one step
        assert measured >= assumed
        assert measured == pytest.approx(h.cfg.can.limits.quick_stop_deceleration_mps2, rel=0.02)
    finally:
        h.close()
