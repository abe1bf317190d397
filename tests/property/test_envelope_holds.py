"""The envelope is conservative: for configs the envelope accepts, the stops the core and the
simulated drives really make take no longer and go no farther than the envelope the config prints.

Configs come from two generators: the config fuzz's seeded mutations of ``config/default.yaml``
(those the envelope accepts) and hypothesis over the keys the stops depend on. Each config runs
the whole daemon in this process (loop, core, DriveBus, two simulated drives booted by SDO, fake
clock): the base drives N at its twist's speed, then one hazard at a time: the hand is lost, an
open palm is shown, the evidence freezes, the supervisor dies (the loop stops, the drives run on).
Time and distance to standstill are read from the drives' own velocity and position.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from runtime.harness import Harness, build_harness
from unit.test_config_fuzz import SEED, _mutate

from supervisor.actuation.kinematics import BaseGeometry
from supervisor.daemon.config_checks import envelope_of, load_checked_config
from supervisor.errors import ConfigError
from supervisor.files.config_file import default_config_path
from supervisor.safety.envelope import Envelope
from supervisor.vocabulary import Direction, EvidenceSample, Gesture, HandEvidence, State

POINT_N = HandEvidence(Gesture.POINTING, 0.95, Direction.N)
OPEN_PALM = HandEvidence(Gesture.OPEN_PALM, 0.95)


class Source:
    """Hand evidence the test sets; ``frozen``: the last capture time stays (a stalled camera)."""

    def __init__(self) -> None:
        self.hand: HandEvidence | None = None
        self.reset_next = False
        self.frozen_t: float | None = None

    def poll(self, now: float) -> EvidenceSample:
        reset, self.reset_next = self.reset_next, False
        t = now if self.frozen_t is None else self.frozen_t
        return EvidenceSample(evidence_t=t, hand=self.hand, reset_requested=reset)

    def close(self) -> None:
        pass


def _state(h: Harness) -> tuple[float, float]:
    """(fastest wheel speed m/s, mean wheel position m) from the simulated drives."""
    per_m = BaseGeometry.from_config(h.cfg.can).counts_per_metre
    return max(abs(s.velocity) for s in h.sims) / per_m, max(abs(s.position) for s in h.sims) / per_m


def _drive(h: Harness, source: Source) -> None:
    """From any state to driving N at the twist's steady speed."""
    source.frozen_t, source.hand = None, None
    h.run_ticks(5)
    if h.records[-1].result.state is State.ESTOP:
        source.reset_next = True
        h.run_until(lambda r: r.result.state is State.IDLE)
    source.hand = POINT_N
    h.run_until(lambda r: r.result.state is State.EXECUTING)
    speeds: list[float] = []

    def steady(_r: object) -> bool:
        speeds.append(_state(h)[0])
        return len(speeds) > 3 and speeds[-1] > 0 and speeds[-1] == speeds[-2] == speeds[-3]

    h.run_until(steady)


def _to_standstill(h: Harness, step: Callable[[], None], max_s: float = 30.0) -> tuple[float, float]:
    """(seconds, metres) from now until both drives stand still, stepping with ``step``."""
    t0, (_, x0) = h.clock.t, _state(h)
    while _state(h)[0] > 0.0:
        step()
        assert h.clock.t - t0 < max_s, "no standstill"
    return h.clock.t - t0, _state(h)[1] - x0


def _dead_supervisor_step(h: Harness) -> Callable[[], None]:
    def step() -> None:  # no tick, no frame from the supervisor: only the drives go on
        h.clock.t += h.loop.period_s
        for sim in h.sims:
            sim.step(h.clock.t)

    return step


def check_within_envelope(cfg_overrides: dict[str, object]) -> None:
    source = Source()
    h = build_harness(source, overrides=cfg_overrides, boot=True)
    envelope: Envelope = envelope_of(h.cfg)
    tick = h.loop.period_s
    try:
        h.run_until(lambda r: r.feedback.odometry is not None)
        measured: dict[str, tuple[float, float]] = {}
        _drive(h, source)
        source.hand = None
        measured["controlled_stop"] = _to_standstill(h, lambda: h.run_ticks(1))
        _drive(h, source)
        source.hand = OPEN_PALM
        t, d = _to_standstill(h, lambda: h.run_ticks(1))
        measured["estop"] = (t, d)
        _drive(h, source)
        source.frozen_t = h.clock.t
        measured["stale_evidence"] = _to_standstill(h, lambda: h.run_ticks(1))
        _drive(h, source)
        measured["supervisor_death"] = _to_standstill(h, _dead_supervisor_step(h))
    finally:
        h.close()
    bounds = {
        "controlled_stop": envelope.hazard("controlled_stop"),
        "stale_evidence": envelope.hazard("stale_evidence"),
        "supervisor_death": envelope.hazard("supervisor_death"),
    }
    estop_t = envelope.hazard("estop_gesture").time_s + envelope.hazard("quick_stop").time_s
    estop_d = envelope.hazard("estop_gesture").distance_m + envelope.hazard("quick_stop").distance_m
    # one tick of slack: the envelope counts from the event, the harness from the tick before it
    slack_t, slack_d = tick, envelope.speed_mps * tick
    for name, hazard in bounds.items():
        t, d = measured[name]
        assert t <= hazard.time_s + slack_t and d <= hazard.distance_m + slack_d, (name, measured, hazard)
    assert measured["estop"][0] <= estop_t + slack_t and measured["estop"][1] <= estop_d + slack_d, measured
    print({k: (round(t, 3), round(d, 3)) for k, (t, d) in measured.items()})


def _accepted(overrides: dict[str, object]) -> bool:
    try:
        envelope_of(load_checked_config(None, overrides))
    except ConfigError:
        return False
    return True


safety_terms = st.fixed_dictionaries({
    "control": st.fixed_dictionaries({
        "hand_lost_timeout_s": st.sampled_from([0.05, 0.3, 0.8]),
        "evidence_stale_timeout_s": st.sampled_from([0.1, 0.5, 1.0]),
    }),
    "can": st.fixed_dictionaries({
        "limits": st.fixed_dictionaries({
            "stop_deceleration_mps2": st.sampled_from([0.3, 0.5, 1.2]),
            "quick_stop_deceleration_mps2": st.sampled_from([1.0, 1.5, 3.0]),
        }),
        "left_drive": st.fixed_dictionaries({"consumer_heartbeat_ms": st.sampled_from([100, 250, 900])}),
        "right_drive": st.fixed_dictionaries({"consumer_heartbeat_ms": st.sampled_from([100, 250, 900])}),
    }),
    "gestures": st.fixed_dictionaries({"pointing": st.fixed_dictionaries({
        "directions": st.fixed_dictionaries({"N": st.fixed_dictionaries({
            "linear": st.sampled_from([0.1, 0.3, 0.5]), "angular": st.just(0.0)})}),
    })}),
})  # fmt: skip


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(safety_terms)
def test_the_real_stops_stay_within_the_envelope_for_accepted_safety_terms(
    overrides: dict[str, object],
) -> None:
    if not _accepted(overrides):
        return  # refused configs have no envelope to hold
    check_within_envelope(overrides)


def test_the_real_stops_stay_within_the_envelope_for_accepted_fuzzed_configs(tmp_path: Path) -> None:
    base = default_config_path().read_text(encoding="utf-8")
    default = load_checked_config(default_config_path())
    rng = random.Random(SEED)
    path = tmp_path / "fuzz.yaml"
    checked = 0
    for _ in range(300):
        text = _mutate(base, rng)
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        try:
            cfg = load_checked_config(path)
        except ConfigError:
            continue
        if cfg == default:
            continue  # a mutation of a comment or a no-op changes nothing to check
        check_within_envelope(cfg.model_dump(mode="json"))
        checked += 1
        if checked == 2:
            break
    assert checked == 2
