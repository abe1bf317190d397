"""The safety envelope: for each hazard the chain of terms, the worst-case time and distance to
standstill, and the bound it must keep (pure).

``compute_envelope(cfg, drives, measured_latency_s)`` works the config through, hazard by hazard,
with what each drive will really do (:class:`~supervisor.safety.drive_model.DriveModel`, built
from its EDS at the edge) and, when given, the measured p99 latency (``check-config --bench``).
Terms that code decides are computed by running that code: the e-stop gesture's recognition time
by the real evidence filter and hold logic (:mod:`supervisor.safety.gesture_step`), the person
distance by the real estimator (:mod:`supervisor.safety.person_check`), the protective
separation distance by the core's own formula (:mod:`supervisor.core.zones`).

Each bound names its source (ISO 13855, ISO/TS 15066, IEC 60204-1 stop categories, CiA 301 /
CiA 402, ISO 13850). :meth:`Envelope.problems` is every bound broken, as ``(YAML path, message)``
with the consequence in seconds and metres; ``check-config``, ``run`` and a reload refuse them
alike (:mod:`supervisor.daemon.config_checks`). Watchdog bounds a slow test rig may exceed are
checked, with their acknowledgement, by :mod:`supervisor.config.safety_design`; the envelope shows
them with their margin. The worked example is ``docs/safety-envelope.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from supervisor.config.gestures import GesturesConfig
from supervisor.config.perception import EvidenceFilterConfig
from supervisor.config.proximity import ProximityConfig, ZoneMode
from supervisor.config.safety_design import (
    DRIVE_WATCHDOG_S,
    MAX_DEAD_MAN_MS,
    MIN_RESET_CONFIDENCE,
    WATCHDOG_LIMITS,
)
from supervisor.config.schema import SupervisorConfig
from supervisor.core.zones import separation_distances
from supervisor.safety.drive_model import DriveModel
from supervisor.safety.gesture_step import SHOWN_CONFIDENCE, time_to_act
from supervisor.safety.person_check import DISTANCE_TOLERANCE, NEAR_M, Sighting, sight
from supervisor.vocabulary import Gesture, GestureAction

Loc = tuple[str | int, ...]
Problem = tuple[Loc, str]

# ISO 13850 4.1.1 asks the e-stop to act as fast as practicable: the gesture's own part (filter
# and hold, what the config decides) at most this, in the order of the 0.15 s hold bound
MAX_ESTOP_RECOGNITION_S = 0.25
# IEC 60204-1 9.2.2 stop category 1: a controlled stop (hand lost, STOP) must end in standstill;
# hand-lost watchdog (1 s) plus a ramp at the base's speed: at most this in all
MAX_CONTROLLED_STOP_S = 2.0
# the EStop frame is repeated while latched: a drive that missed one hears the next within its
# own watchdog (the SupervisorHeartbeat's 0.2 s)
MAX_ESTOP_REPEAT_S = DRIVE_WATCHDOG_S
# IEC 60204-1 9.2.3 / ISO 12100 6.2.11.4: no unintended start. A motion gesture is held and seen
MIN_MOTION_HOLD_S = 0.5
MIN_MOTION_CONFIDENCE = MIN_RESET_CONFIDENCE
# a pose threshold above this drops people the model does see (a design bound: MediaPipe's own
# default is 0.5; scores of real people were not measured for it)
MAX_POSE_THRESHOLD = 0.8
MIN_POSES = 2  # the operator and at least one other person
# a proximity stop clears by itself only after the zone was seen empty for a while, and a person
# lost from view inside it is presumed there long enough to have walked out of it
MIN_AUTO_CLEAR_S = 1.0
MIN_LOST_IN_ZONE_S = 5.0
# the far person check stops here: 1280 px at 60° ranges an adult to about this far
MAX_RANGE_CHECK_M = 8.0


@dataclass(frozen=True, slots=True)
class Term:
    """One link of a hazard's chain: a time, a distance, or both, and where it comes from."""

    name: str
    seconds: float | None = None
    metres: float | None = None
    source: str = ""

    def text(self) -> str:
        parts = [
            f"{self.seconds:.3f} s" if self.seconds is not None else "",
            f"{self.metres:.2f} m" if self.metres is not None else "",
        ]
        value = " ".join(p for p in parts if p)
        return f"{self.name} {value}" + (f" [{self.source}]" if self.source else "")


@dataclass(frozen=True, slots=True)
class Bound:
    """What a hazard must keep, its source, how much room is left, and the refusal if broken."""

    text: str
    standard: str
    margin: str
    ok: bool
    key: Loc = ()
    message: str = ""
    acknowledgement: str | None = None  # the acknowledgement that permits breaking it
    enforced_here: bool = True  # False: config/safety_design.py refuses it (with acknowledgement)

    def problem(self) -> Problem | None:
        return None if self.ok or not self.enforced_here else (self.key, self.message)


@dataclass(frozen=True, slots=True)
class Hazard:
    """One hazard, worked through: ``time_s`` / ``distance_m`` to standstill (inf: never)."""

    name: str
    what: str
    chain: tuple[Term, ...]
    time_s: float
    distance_m: float
    bounds: tuple[Bound, ...]
    worst: str | None = None  # what the table says instead of the time and distance


@dataclass(frozen=True, slots=True)
class Envelope:
    """Every hazard of one config with its drives and latency."""

    speed_mps: float
    hazards: tuple[Hazard, ...]

    def hazard(self, name: str) -> Hazard:
        return next(h for h in self.hazards if h.name == name)

    def problems(self) -> list[Problem]:
        """Every broken bound this module enforces, ``(YAML path, message)``."""
        return [p for h in self.hazards for b in h.bounds if (p := b.problem()) is not None]

    def table(self) -> list[str]:
        """The envelope for ``check-config --show``: hazard, chain, worst case, bound, margin."""
        lines = [f"safety envelope (worst case at {self.speed_mps:g} m/s; docs/safety-envelope.md):"]
        for h in self.hazards:
            if h.worst is not None:
                worst = h.worst
            elif math.isnan(h.time_s):
                worst = "(a condition, no time chain)"
            elif math.isinf(h.time_s):
                worst = "never stops"
            else:
                worst = f"{h.time_s:.3f} s, {h.distance_m:.2f} m"
            lines.append(f"  {h.name}: {h.what} -> {worst}")
            lines += [f"      {t.text()}" for t in h.chain]
            for b in h.bounds:
                state = "ok" if b.ok else ("ACKNOWLEDGED" if b.acknowledgement else "BROKEN")
                ack = f" (acknowledge.{b.acknowledgement} permits more)" if b.acknowledgement else ""
                lines.append(f"      bound: {b.text} [{b.standard}]{ack}: margin {b.margin}, {state}")
        return lines


def _running(name: str, seconds: float, v: float, source: str) -> Term:
    """A wait during which the base runs on at ``v``."""
    return Term(name, seconds, v * seconds, source)


def _tick_and_bus(cfg: SupervisorConfig, v: float) -> Term:
    wait = cfg.control.period_s + cfg.proximity.separation.bus_latency_s
    return _running("next control tick + bus", wait, v, "control.rate_hz, proximity.separation.bus_latency_s")


def _ramp(v: float, a: float) -> tuple[float, float]:
    """Time and distance of a ramp from ``v`` to standstill at ``a``: never, when ``a`` is not
    positive (a deceleration so small it is written to the drive as 0 counts/s²)."""
    if a <= 0.0:
        return math.inf, math.inf
    return v / a, v * v / (2 * a)


def _fmt_s(value: float) -> str:
    return "never" if math.isinf(value) else f"{value:.3f} s"


def _drives_or_config(cfg: SupervisorConfig, drives: Sequence[DriveModel]) -> tuple[DriveModel, ...]:
    """The drive models; without any (a config checked alone), the config's own values."""
    if drives:
        return tuple(drives)
    lim = cfg.can.limits
    out = []
    for side, node in (("left", cfg.can.left_node_id), ("right", cfg.can.right_node_id)):
        setup = getattr(cfg.can, f"{side}_drive")
        key = (
            "consumer_heartbeat_ms"
            if setup.consumer_heartbeat_ms
            else ("rpdo_deadline_ms" if setup.rpdo_deadline_ms else None)
        )
        ms = getattr(setup, key) if key else None
        out.append(
            DriveModel(
                side,
                node,
                key,
                None if ms is None else ms / 1000.0,
                setup.external_stop_chain,
                lim.quick_stop_deceleration_mps2,
                "configured (no EDS read)",
                lim.stop_deceleration_mps2,
            )
        )
    return tuple(out)


def compute_envelope(
    cfg: SupervisorConfig, drives: Sequence[DriveModel] = (), measured_latency_s: float | None = None
) -> Envelope:
    """The envelope of ``cfg`` with ``drives`` (empty: the config's values) and the measured p99
    capture-to-evidence latency (``None``: not measured; the configured term is used)."""
    models = _drives_or_config(cfg, drives)
    v = cfg.proximity.separation.robot_max_speed_mps
    quick = min(models, key=lambda d: d.quick_stop_mps2)
    hazards = (
        _estop_gesture(cfg, v, measured_latency_s),
        _quick_stop(cfg, v, quick),
        _controlled_stop(cfg, v, models, quick),
        _supervisor_death(cfg, v, models),
        _stale_evidence(cfg, v, quick),
        _separation(cfg, v, quick),
        _person_detection(cfg),
        _unintended_start(cfg),
    )
    return Envelope(v, hazards)


# --- open palm shown -> e-stop decision ------------------------------------------------------


def _latency(cfg: SupervisorConfig, measured: float | None) -> tuple[float, str]:
    configured = cfg.proximity.separation.pipeline_latency_s
    if measured is None:
        return configured, "proximity.separation.pipeline_latency_s (not measured here)"
    source = f"measured p99 plus margin {measured:.3f} s, configured {configured:g} s"
    return max(configured, measured), source


def _recognition(cfg: SupervisorConfig, gesture: Gesture) -> float | None:
    return time_to_act(gesture, cfg.gestures, cfg.perception.evidence_filter, cfg.perception.frame_rate_hz)


def _blame(cfg: SupervisorConfig, gesture: Gesture) -> Loc:
    """The one key whose default makes the e-stop gesture fastest (what to change)."""
    g = gesture.value
    binding = cfg.gestures.binding(gesture)
    assert binding is not None
    default_binding = type(binding).model_fields
    candidates: list[tuple[Loc, SupervisorConfig]] = []
    for name in ("min_confidence", "hold_s"):
        value = default_binding[name].default
        gestures = cfg.gestures.model_copy(update={g: binding.model_copy(update={name: value})})
        candidates.append((("gestures", g, name), cfg.model_copy(update={"gestures": gestures})))
    ef = cfg.perception.evidence_filter
    for name in ("enter_threshold", "min_consistent_frames", "process_std", "measurement_std"):
        value = EvidenceFilterConfig.model_fields[name].default
        perception = cfg.perception.model_copy(
            update={"evidence_filter": ef.model_copy(update={name: value})}
        )
        candidates.append(
            (("perception", "evidence_filter", name), cfg.model_copy(update={"perception": perception}))
        )
    best: tuple[float, Loc] = (_recognition(cfg, gesture) or math.inf, ("perception", "evidence_filter"))
    for loc, changed in candidates:
        t = _recognition(changed, gesture)
        if t is not None and t < best[0]:
            best = (t, loc)
    return best[1]


def _estop_gesture(cfg: SupervisorConfig, v: float, measured: float | None) -> Hazard:
    latency, latency_source = _latency(cfg, measured)
    period = cfg.control.period_s
    estops = [
        g for g in Gesture if (b := cfg.gestures.binding(g)) is not None and b.action is GestureAction.ESTOP
    ]
    times = {g: _recognition(cfg, g) for g in estops}
    reachable = {g: t for g, t in times.items() if t is not None}
    gesture = min(reachable, key=lambda g: reachable[g]) if reachable else (estops[0] if estops else None)
    recog = math.inf if gesture is None or gesture not in reachable else reachable[gesture]
    name = gesture.value if gesture else "none"
    chain = (
        Term("capture to evidence (pipeline latency p99)", latency, None, latency_source),
        Term(
            f"{name} through the evidence filter and hold at {cfg.perception.frame_rate_hz:g} frames/s "
            f"(classifier {SHOWN_CONFIDENCE})",
            recog,
            None,
            f"perception.evidence_filter, gestures.{name}.hold_s / min_confidence",
        ),
        Term("next control tick", period, None, "1 / control.rate_hz"),
    )
    total = latency + recog + period
    ok = recog <= MAX_ESTOP_RECOGNITION_S + 1e-9
    key = _blame(cfg, gesture) if gesture is not None and not ok else ("gestures",)
    rate = f"at {cfg.perception.frame_rate_hz:g} frames/s through the evidence filter and hold"
    if math.isinf(recog):
        message = (f"a steady open palm (classifier {SHOWN_CONFIDENCE}) is never acted on {rate} "
                   "(10 s tried): the e-stop gesture is unreachable; at most "
                   f"{MAX_ESTOP_RECOGNITION_S} s")  # fmt: skip
    else:
        message = (f"a steady open palm takes {recog:.3f} s to act on {rate}: the base runs on "
                   f"{v * total:.2f} m at {v:g} m/s before the e-stop decision ({total:.3f} s with the "
                   f"latency); at most {MAX_ESTOP_RECOGNITION_S} s")  # fmt: skip
    bound = Bound(
        f"filter + hold <= {MAX_ESTOP_RECOGNITION_S} s",
        "ISO 13850 4.1.1",
        _fmt_s(MAX_ESTOP_RECOGNITION_S - recog),
        ok,
        key,
        message,
    )
    return Hazard("estop_gesture", "open palm shown -> e-stop decision", chain, total, v * total, (bound,))


# --- e-stop decision -> standstill under quick stop ------------------------------------------


def _quick_stop(cfg: SupervisorConfig, v: float, quick: DriveModel) -> Hazard:
    sep, can = cfg.proximity.separation, cfg.can
    a = quick.quick_stop_mps2
    chain = (
        Term(
            "stop frame on the bus",
            sep.bus_latency_s,
            v * sep.bus_latency_s,
            "proximity.separation.bus_latency_s",
        ),
        Term(
            "one lost EStop frame, repeated",
            can.estop_repeat_period_s,
            v * can.estop_repeat_period_s,
            "can.estop_repeat_period_s",
        ),
        Term(
            f"quick-stop ramp at {a:g} m/s² ({quick.side} drive)",
            *_ramp(v, a),
            quick.quick_stop_source,
        ),
    )
    time = sum(t.seconds or 0.0 for t in chain)
    dist = sum(t.metres or 0.0 for t in chain)
    assumed = sep.robot_deceleration_mps2
    softer = cfg.proximity.model_copy(
        update={"separation": sep.model_copy(update={"robot_deceleration_mps2": a})}
    )
    now_sp = separation_distances(cfg.proximity, can.limits).full_speed_m
    real_sp = separation_distances(softer, can.limits).full_speed_m if a > 0.0 else math.inf
    brake = Bound(
        f"drives brake >= proximity.separation.robot_deceleration_mps2 {assumed:g} m/s²",
        "ISO/TS 15066 5.5.4 Ss; CiA 402 0x6085 / 0x6084",
        f"{a - assumed:+.2f} m/s²",
        a >= assumed * (1 - 1e-6),
        ("proximity", "separation", "robot_deceleration_mps2"),
        f"{assumed:g} m/s² is more than the {quick.side} drive (node {quick.node_id}) brakes in a "
        f"quick stop: {a:g} m/s² ({quick.quick_stop_source}); "
        + (
            f"with the real braking the protective separation distance at {v:g} m/s is {real_sp:.2f} m, "
            f"not {now_sp:.2f} m"
            if real_sp > now_sp + 0.005
            else "every protective stop, e-stop and dead-man stop brakes softer than assumed"
        )
        + f": set it to at most {a:g}",
    )
    repeat = can.estop_repeat_period_s
    repeat_bound = Bound(
        f"EStop repeat <= {MAX_ESTOP_REPEAT_S:g} s",
        "IEC 60204-1 9.2.5.4 (e-stop persists)",
        _fmt_s(MAX_ESTOP_REPEAT_S - repeat),
        repeat <= MAX_ESTOP_REPEAT_S + 1e-9,
        ("can", "estop_repeat_period_s"),
        f"{repeat:g} s: a drive that missed the EStop frame hears it again only {repeat:g} s later "
        "and runs on "
        f"({v * repeat:.2f} m at {v:g} m/s); at most {MAX_ESTOP_REPEAT_S:g} s (the drives' own watchdog)",
    )
    return Hazard(
        "quick_stop",
        "e-stop decision -> standstill (IEC 60204-1 stop category 1)",
        chain,
        time,
        dist,
        (brake, repeat_bound),
    )


# --- STOP / hand lost -> standstill (controlled stop) ----------------------------------------


def _controlled_stop(
    cfg: SupervisorConfig, v: float, models: tuple[DriveModel, ...], quick: DriveModel
) -> Hazard:
    ctl, can, sep = cfg.control, cfg.can, cfg.proximity.separation
    a = min([can.limits.stop_deceleration_mps2, *(d.controlled_stop_mps2 for d in models)])
    ramp_s, ramp_m = _ramp(v, a)
    before = ctl.hand_lost_timeout_s + ctl.period_s + sep.bus_latency_s
    chain = [
        _running("hand lost watchdog", ctl.hand_lost_timeout_s, v, "control.hand_lost_timeout_s"),
        _tick_and_bus(cfg, v),
    ]
    if ramp_s <= can.stop_timeout_s:
        chain.append(
            Term(
                f"controlled ramp at {a:g} m/s²", ramp_s, ramp_m, "can.limits.stop_deceleration_mps2"
            )
        )
    else:  # the drive misses its stop deadline: drive_fault, then the quick stop from what is left
        left = v - a * can.stop_timeout_s
        chain.append(
            Term(
                f"controlled ramp at {a:g} m/s² until the stop deadline",
                can.stop_timeout_s,
                (v + left) / 2 * can.stop_timeout_s,
                "can.stop_timeout_s",
            )
        )
        chain.append(
            Term(
                f"drive_fault, quick stop at {quick.quick_stop_mps2:g} m/s²",
                *_ramp(left, quick.quick_stop_mps2),
                quick.quick_stop_source,
            )
        )
    time = sum(t.seconds or 0.0 for t in chain)
    dist = sum(t.metres or 0.0 for t in chain)
    key: Loc = (
        ("can", "limits", "stop_deceleration_mps2")
        if ramp_s > MAX_CONTROLLED_STOP_S - before
        else ("control", "hand_lost_timeout_s")
    )
    value = (
        can.limits.stop_deceleration_mps2 if key[-1] == "stop_deceleration_mps2" else ctl.hand_lost_timeout_s
    )
    unit = "m/s²" if key[-1] == "stop_deceleration_mps2" else "s"
    bound = Bound(
        f"hand lost -> standstill <= {MAX_CONTROLLED_STOP_S:g} s",
        "IEC 60204-1 9.2.2 stop category 1",
        _fmt_s(MAX_CONTROLLED_STOP_S - time),
        time <= MAX_CONTROLLED_STOP_S + 1e-9,
        key,
        f"{value:g} {unit}: when the hand is lost (or STOP shown) the base rolls on for {time:.1f} s "
        f"({dist:.2f} m at {v:g} m/s) before standstill; at most {MAX_CONTROLLED_STOP_S:g} s",
    )
    limit, why = WATCHDOG_LIMITS[("can", "stop_timeout_s")]
    deadline = Bound(
        f"stop deadline <= {limit:g} s",
        "IEC 60204-1 9.2.2 (stop monitoring)",
        _fmt_s(limit - can.stop_timeout_s),
        can.stop_timeout_s <= limit,
        acknowledgement="long_watchdogs",
        enforced_here=False,
    )
    del why
    return Hazard(
        "controlled_stop", "STOP / hand lost -> standstill", tuple(chain), time, dist, (bound, deadline)
    )


# --- supervisor death -> standstill ----------------------------------------------------------


def _supervisor_death(cfg: SupervisorConfig, v: float, models: tuple[DriveModel, ...]) -> Hazard:
    chain: list[Term] = []
    bounds: list[Bound] = []
    worst_t, worst_d = 0.0, 0.0
    for d in models:
        if d.dead_man_s is None:
            chain.append(
                Term(
                    f"{d.side} drive: no dead-man"
                    + (", external stop chain declared" if d.external_stop_chain else ""),
                    None,
                    None,
                    f"can.{d.side}_drive",
                )
            )
            # refused by the boot configuration (drive_setup.static_errors) unless declared
            continue
        a = d.quick_stop_mps2
        ramp_s, ramp_m = _ramp(v, a)
        t, m = d.dead_man_s + ramp_s, v * d.dead_man_s + ramp_m
        chain.append(
            Term(
                f"{d.side} drive: dead-man {d.dead_man_key} then quick stop at {a:g} m/s²",
                t,
                m,
                f"can.{d.side}_drive.{d.dead_man_key}; {d.quick_stop_source}",
            )
        )
        worst_t, worst_d = max(worst_t, t), max(worst_d, m)
        ms = d.dead_man_s * 1000.0
        bounds.append(
            Bound(
                f"{d.side} dead-man <= {MAX_DEAD_MAN_MS} ms",
                "CiA 301 0x1016 / 0x1400:05; IEC 60204-1 9.2.2 category 1",
                f"{MAX_DEAD_MAN_MS - ms:.0f} ms",
                ms <= MAX_DEAD_MAN_MS,
                acknowledgement="long_watchdogs",
                enforced_here=False,
            )
        )
    external = [d.side for d in models if d.dead_man_s is None]
    worst = (f"{', '.join(external)}: the declared external stop chain (not computed here)"
             if external else None)  # fmt: skip
    return Hazard(
        "supervisor_death",
        "supervisor dies -> standstill (drive's own dead-man)",
        tuple(chain),
        math.inf if external else worst_t,
        math.inf if external else worst_d,
        tuple(bounds),
        worst,
    )


# --- camera stall / stale evidence -> standstill ---------------------------------------------


def _stale_evidence(cfg: SupervisorConfig, v: float, quick: DriveModel) -> Hazard:
    ctl = cfg.control
    a = quick.quick_stop_mps2
    chain = (
        _running(
            "last evidence goes stale",
            ctl.evidence_stale_timeout_s,
            v,
            "control.evidence_stale_timeout_s (a stalled camera delivers none)",
        ),
        _tick_and_bus(cfg, v),
        Term(f"quick-stop ramp at {a:g} m/s²", *_ramp(v, a), quick.quick_stop_source),
    )
    time = sum(t.seconds or 0.0 for t in chain)
    dist = sum(t.metres or 0.0 for t in chain)
    bounds = tuple(
        Bound(
            f"{'.'.join(key)} <= {limit:g} s",
            "IEC 60204-1 9.4.2 (fault detection)",
            _fmt_s(limit - value),
            value <= limit,
            acknowledgement="long_watchdogs",
            enforced_here=False,
        )
        for key in (("control", "evidence_stale_timeout_s"), ("perception", "camera_timeout_s"))
        for limit, _ in [WATCHDOG_LIMITS[key]]
        for value in [getattr(getattr(cfg, key[0]), key[1])]
    )
    return Hazard("stale_evidence", "camera stall / stale evidence -> standstill", chain, time, dist, bounds)


# --- the protective separation distance (ISO/TS 15066 SSM) -----------------------------------


def _separation(cfg: SupervisorConfig, v: float, quick: DriveModel) -> Hazard:
    prox = cfg.proximity
    zones = separation_distances(prox, cfg.can.limits)
    terms = zones.terms
    chain: list[Term] = []
    bounds: list[Bound] = []
    if zones.ssm is not None and terms is not None:
        ssm = zones.ssm
        chain = [
            Term(
                "Tr = pipeline latency + control period + bus",
                terms.reaction_time_s,
                None,
                "proximity.separation",
            ),
            Term(
                f"braking a = min(robot_deceleration_mps2, stop ramp) {ssm.deceleration_mps2:g} m/s²",
                terms.stopping_time_s,
                None,
                "Ts at full speed",
            ),
            Term("Sh = vh (Tr + Ts)", None, terms.human_m, "ISO 13855 walking speed"),
            Term("Sr = v Tr", None, terms.robot_reaction_m),
            Term("Ss = v² / 2a", None, terms.robot_stopping_m),
            Term("C + Zd + Zr", None, ssm.constant_m, "ISO 13855 reach, measurement, robot"),
            Term("Sp(0): no motion inside (protective stop)", None, zones.protective_m),
            Term(
                f"allowed speed at 2 m: {ssm.allowed_speed(2.0):.3f} m/s; at 3 m: "
                f"{ssm.allowed_speed(3.0):.3f} m/s",
                None,
                None,
                "SSM, core/zones.py",
            ),
        ]
        time, dist = terms.reaction_time_s + terms.stopping_time_s, zones.full_speed_m
    else:
        chain = [
            Term("explicit protective distance", None, zones.protective_m, "proximity.protective_distance_m")
        ]
        time, dist = math.nan, zones.protective_m
    for key, value, limit in (
        (("auto_clear_after_s",), prox.auto_clear_after_s, MIN_AUTO_CLEAR_S),
        (("lost_in_zone_timeout_s",), prox.lost_in_zone_timeout_s, MIN_LOST_IN_ZONE_S),
    ):
        if value is None:
            bounds.append(
                Bound(
                    f"proximity.{key[0]} null or >= {limit:g} s",
                    "ISO 10218-2 5.5.4 (restart)",
                    "null: needs a reset",
                    True,
                )
            )
            continue
        what = (
            "a proximity stop clears after the zone looked empty for only"
            if key[0] == "auto_clear_after_s"
            else "a person lost from view inside the protective zone counts as gone after"
        )
        bounds.append(
            Bound(
                f"proximity.{key[0]} null or >= {limit:g} s",
                "ISO 10218-2 5.5.4 (restart)",
                _fmt_s(value - limit),
                value >= limit,
                ("proximity", *key),
                f"{value:g} s: {what} {value:g} s, and the base may move again towards a person "
                f"still there ({v:g} m/s); at least {limit:g} s (or null: an operator's reset)",
            )
        )
    del quick
    return Hazard(
        "separation",
        f"person approaching -> protective separation distance at {v:g} m/s",
        tuple(chain),
        time,
        dist,
        tuple(bounds),
    )


# --- person detection: the camera model, the priors and the pose thresholds ------------------


def _camera_key(prox: ProximityConfig) -> Loc:
    name = "focal_length_px" if prox.camera.focal_length_px is not None else "horizontal_fov_deg"
    return ("proximity", "camera", name)


def _person_detection(cfg: SupervisorConfig) -> Hazard:
    prox, pose = cfg.proximity, cfg.perception.pose
    # where the speed limit begins (a braking so soft that it lies beyond the camera's range is
    # the controlled-stop row's problem, not the camera's)
    far = min(
        MAX_RANGE_CHECK_M,
        (
            separation_distances(prox, cfg.can.limits).full_speed_m
            if prox.mode is ZoneMode.ISO_TS_15066
            else prox.warning_distance_m
        ),
    )
    chain: list[Term] = []
    bounds: list[Bound] = []
    if pose.enabled:
        # 1 m, and where the speed limit begins: a person must be ranged from there on
        sightings: list[Sighting] = [sight(prox, pose, NEAR_M), sight(prox, pose, far)]
        for s in sightings:
            read = "not ranged" if s.read_m is None else f"read {s.read_m:.2f} m ± {s.sigma_m or 0:.2f}"
            chain.append(
                Term(
                    f"standard adult at {s.true_m:.2f} m: {read}, shoulders {s.shoulder_px:.0f} px",
                    None,
                    s.read_m,
                    "proximity.camera, proximity.body, real estimator",
                )
            )
        for s in sightings:
            why = s.problem()
            body_fixes = (
                sight(prox.model_copy(update={"body": type(prox.body)()}), pose, s.true_m).problem() is None
            )
            key: Loc = ("proximity", "body") if why and s.torso_in_image and body_fixes else _camera_key(prox)
            err = s.error
            bounds.append(
                Bound(
                    f"person at {s.true_m:.2f} m read within {DISTANCE_TOLERANCE:.0%}",
                    "ISO/TS 15066 5.5.4 (separation measured); ISO 13855 (detection)",
                    "n/a" if err is None else f"{DISTANCE_TOLERANCE - abs(err):.1%}",
                    why is None,
                    key,
                    f"{why}; "
                    + (
                        "the protective stop never sees a person that near"
                        if s.true_m == NEAR_M
                        else "where the speed limit begins (Sp at full speed) a person is not "
                        "ranged, so the base drives at them at full speed"
                    )
                    if why
                    else "",
                )
            )
        for name in ("min_detection_confidence", "min_presence_confidence", "min_tracking_confidence"):
            value = getattr(pose, name)
            bounds.append(
                Bound(
                    f"pose.{name} <= {MAX_POSE_THRESHOLD}",
                    "ISO 13855 (detection capability)",
                    f"{MAX_POSE_THRESHOLD - value:.2f}",
                    value <= MAX_POSE_THRESHOLD,
                    ("perception", "pose", name),
                    f"{value:g}: every person the pose model scores below {value:g} is dropped "
                    "(at 1: everyone), so they are never in the protective zone; at most "
                    f"{MAX_POSE_THRESHOLD} (pose.enabled: false needs acknowledge.no_person_detection)",
                )
            )
        bounds.append(
            Bound(
                f"pose.num_poses >= {MIN_POSES}",
                "ISO/TS 15066 5.5.4 (every person)",
                f"{pose.num_poses - MIN_POSES}",
                pose.num_poses >= MIN_POSES,
                ("perception", "pose", "num_poses"),
                f"{pose.num_poses}: only the operator is seen; a second person walking up to the "
                f"robot is never ranged; at least {MIN_POSES}",
            )
        )
    else:
        chain.append(
            Term(
                "pose off: acknowledge.no_person_detection",
                None,
                None,
                str(cfg.acknowledge.no_person_detection),
            )
        )
    hands = cfg.perception.hands
    for name in ("min_detection_confidence", "min_presence_confidence"):
        value = getattr(hands, name)
        bounds.append(
            Bound(
                f"hands.{name} <= {MAX_POSE_THRESHOLD}",
                "ISO 13850 4.1.1 (e-stop reachable)",
                f"{MAX_POSE_THRESHOLD - value:.2f}",
                value <= MAX_POSE_THRESHOLD,
                ("perception", "hands", name),
                f"{value:g}: most hands are never detected, so the e-stop gesture is "
                "unreachable; "
                f"at most {MAX_POSE_THRESHOLD}",
            )
        )
    return Hazard(
        "person_detection", "a person in view -> ranged", tuple(chain), math.nan, math.nan, tuple(bounds)
    )


# --- unintended start ------------------------------------------------------------------------


def _unintended_start(cfg: SupervisorConfig) -> Hazard:
    gestures: GesturesConfig = cfg.gestures
    chain: list[Term] = []
    bounds: list[Bound] = []
    for g in Gesture:
        b = gestures.binding(g)
        if b is None or b.action not in (GestureAction.NAVIGATE, GestureAction.HOME):
            continue
        chain.append(
            Term(
                f"{g.value} ({b.action.value}): held {b.hold_s:g} s at >= {b.min_confidence:g}",
                b.hold_s,
                None,
                f"gestures.{g.value}",
            )
        )
        bounds.append(
            Bound(
                f"{g.value}.hold_s >= {MIN_MOTION_HOLD_S:g} s",
                "IEC 60204-1 9.2.3; ISO 12100 6.2.11.4",
                _fmt_s(b.hold_s - MIN_MOTION_HOLD_S),
                b.hold_s >= MIN_MOTION_HOLD_S,
                ("gestures", g.value, "hold_s"),
                f"{b.hold_s:g} s: a hand passing through the view in that shape starts the base "
                f"({b.action.value}); a motion gesture must be held at least "
                f"{MIN_MOTION_HOLD_S:g} s",
            )
        )
        bounds.append(
            Bound(
                f"{g.value}.min_confidence >= {MIN_MOTION_CONFIDENCE:g}",
                "IEC 60204-1 9.2.3",
                f"{b.min_confidence - MIN_MOTION_CONFIDENCE:.2f}",
                b.min_confidence >= MIN_MOTION_CONFIDENCE,
                ("gestures", g.value, "min_confidence"),
                f"{b.min_confidence:g}: any unclear hand shape starts the base "
                f"({b.action.value}); "
                f"a motion gesture must be seen with at least {MIN_MOTION_CONFIDENCE:g}",
            )
        )
    return Hazard(
        "unintended_start", "a hand passing by -> motion", tuple(chain), math.nan, math.nan, tuple(bounds)
    )
