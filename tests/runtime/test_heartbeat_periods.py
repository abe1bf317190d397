"""The supervisor's heartbeats go out at their configured periods, not rounded up to whole ticks.

Counted in ticks of the fake clock (the loop's own time), on the frames the daemon sent.
"""

from __future__ import annotations

import itertools

import pytest

from supervisor.config.heartbeats import worst_interval_s
from supervisor.errors import ConfigError
from supervisor.files.config_file import load_config

from .harness import StaticSource, build_harness


@pytest.mark.parametrize("rate_hz", [50.0, 30.0])  # 50 ms on 20 ms and on 33 ms ticks
def test_nmt_and_dbc_heartbeats_keep_their_configured_period_on_average(rate_hz: float) -> None:
    separation = {"separation": {"control_period_s": 1.0 / rate_hz}}  # the protective distance's term
    h = build_harness(StaticSource(), overrides={"control": {"rate_hz": rate_hz}, "proximity": separation})
    try:
        h.run_ticks(600)
        tick = h.loop.period_s
        for cob_id, period in ((0x700 + h.cfg.can.supervisor_node_id, h.cfg.can.nmt_heartbeat_period_s),
                               (h.codec.heartbeat_id, h.cfg.can.supervisor_heartbeat_period_s)):  # fmt: skip
            ticks = [f.tick for f in h.tx if f.arbitration_id == cob_id]
            intervals = [(b - a) * tick for a, b in itertools.pairwise(ticks)]
            mean = sum(intervals) / len(intervals)
            print(f"0x{cob_id:03X} at {rate_hz:g} Hz: mean {mean * 1000:.2f} ms (configured "
                  f"{period * 1000:g} ms), longest {max(intervals) * 1000:.1f} ms")  # fmt: skip
            assert len(intervals) > 100
            assert mean == pytest.approx(period, rel=0.05)
            assert max(intervals) <= worst_interval_s(period, tick) + 1e-9
    finally:
        h.close()


def test_a_heartbeat_period_the_loop_cannot_keep_is_refused() -> None:
    with pytest.raises(ConfigError) as err:
        load_config(None, overrides={"control": {"rate_hz": 5.0},  # 200 ms ticks, 50 ms heartbeats
                                     "proximity": {"separation": {"control_period_s": 0.2}}})  # fmt: skip
    text = str(err.value)
    assert "can.nmt_heartbeat_period_s: 0.05 s cannot be kept: the control loop sends at most once" in text
    assert (
        "can.left_drive.consumer_heartbeat_ms: 250 ms must hold two NMT heartbeats as the loop sends them: "
        "nmt_heartbeat_period_s 0.05 s goes out at intervals of up to 0.2 s on 0.2 s ticks (at least 400 ms)"
    ) in text
