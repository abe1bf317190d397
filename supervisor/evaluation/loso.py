"""Leave-one-source-out: choose the classifier's borders on the other sources, score on the one left out.

The classifier's rules are fixed (their shape follows the safety policy, see
:mod:`supervisor.gestures.classifier`); a few of its borders are *chosen from data* by
:func:`fit_borders`: a deterministic coordinate search over a small grid of each border in
:data:`FITTED_BORDERS`, minimising the policy's cost on the photos it is given:

    cost = 10 x missed stops + 5 x false motion + 1 x false stops + 1 x any other error

(a missed stop is the worst error, false motion the next, a false stop an annoyance; gesture
photos read as a *different* motion gesture count as false motion). Ties go to the value
nearest the geometric default. :func:`leave_one_source_out` runs that choice once per source on
all the *other* sources and scores the left-out source with what was chosen, then pools: that
pooled figure is the one that counts, because no border was chosen on the photos it is scored on.
The shipped defaults (:data:`~supervisor.gestures.classifier.DEFAULT_PARAMS`) are the choice on
all sources, printed by ``gesture-supervisor evaluate ... --loso``.

The finger-curl and thumb-reach borders are not fitted: fitting them too made the pooled held-out
figure worse on the development photographs (rotated pointing 84.2 % instead of 85.0 %, one more
false motion), the mark of borders that follow the photos rather than the hands; they stay where
the joint geometry puts them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

from supervisor.evaluation.runner import Case, classify
from supervisor.evaluation.scoring import MOTION, NEGATIVE, STOP, Outcome
from supervisor.evaluation.shape_training import train_checks
from supervisor.gestures.classifier import DEFAULT_PARAMS, ClassifierParams
from supervisor.gestures.shape_check import ShapeCheck

#: Borders chosen from data, with the candidates tried (everything else is geometry).
FITTED_BORDERS: dict[str, tuple[float, ...]] = {
    "thumb_across_below": (-0.5, -0.45, -0.4, -0.35, -0.3, -0.25, -0.2, -0.15, -0.1, -0.05, 0.0),
    "fist_thumb_gap_max": (0.35, 0.4, 0.45, 0.48, 0.5, 0.55, 0.6, 0.7),
    "knuckle_up_tolerance_deg": (25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 60.0),
    "thumb_up_tolerance_deg": (30.0, 35.0, 40.0, 45.0, 50.0, 55.0),
    "index_in_plane_ratio": (0.25, 0.3, 0.35, 0.4, 0.45, 0.5),
}
WEIGHTS = {"missed_stop": 10.0, "false_motion": 5.0, "false_stop": 1.0, "other": 1.0}
#: The stop bias, explicit: the stop border (how far across the palm the thumb may lie) is then
#: loosened as far as the training negatives allow while their false-stop rate stays within this
#: budget (half the 8 % the policy tolerates) and nothing else gets worse.
FALSE_STOP_BUDGET = 0.04
STOP_BORDER = "thumb_across_below"


def cost(outcomes: Sequence[Outcome]) -> float:
    """The policy's cost of a set of outcomes (see the module docstring)."""
    total = 0.0
    for o in outcomes:
        label, predicted = o.sample.label, o.predicted
        if o.rotation_deg or label == "pointing":
            wrong = not o.right_sector if o.sample.direction is not None else not o.correct
        else:
            wrong = not o.correct
        if not wrong:
            continue
        if label == STOP:
            total += WEIGHTS["missed_stop"]
        elif predicted in MOTION:
            total += WEIGHTS["false_motion"]
        elif predicted == STOP and label == NEGATIVE:
            total += WEIGHTS["false_stop"]
        else:
            total += WEIGHTS["other"]
    return total


def fit_borders(cases: Sequence[Case], start: ClassifierParams = DEFAULT_PARAMS,
                passes: int = 2) -> ClassifierParams:
    """The borders of :data:`FITTED_BORDERS` that minimise :func:`cost` on ``cases``."""
    params = start
    measured = [c for c in cases if c.features is not None]  # the others do not depend on borders
    for _ in range(passes):
        for name, candidates in FITTED_BORDERS.items():
            default = getattr(start, name)

            def score(value: float, name: str = name, default: float = default,
                      base: ClassifierParams = params) -> tuple[float, float]:
                try:
                    trial = replace(base, **{name: value})
                except ValueError:  # e.g. a folded border above the extended one
                    return math.inf, 0.0
                return cost(classify(measured, trial, checks=())), abs(value - default)

            params = replace(params, **{name: min(candidates, key=score)})
    return _loosen_stop(measured, params)


def _loosen_stop(cases: Sequence[Case], params: ClassifierParams) -> ClassifierParams:
    """The loosest stop border within :data:`FALSE_STOP_BUDGET` that costs nothing else."""
    negatives = sum(c.sample.label == NEGATIVE and c.rotation_deg == 0 for c in cases) or 1

    def other_cost_and_false_stop_rate(value: float) -> tuple[float, float]:
        outcomes = classify(cases, replace(params, **{STOP_BORDER: value}), checks=())
        false_stops = [o for o in outcomes if o.sample.label == NEGATIVE and o.predicted == STOP]
        return cost(outcomes) - WEIGHTS["false_stop"] * len(false_stops), len(false_stops) / negatives

    base_cost, _ = other_cost_and_false_stop_rate(getattr(params, STOP_BORDER))
    for value in sorted(FITTED_BORDERS[STOP_BORDER]):  # loosest first
        other, false_stop_rate = other_cost_and_false_stop_rate(value)
        if other <= base_cost and false_stop_rate <= FALSE_STOP_BUDGET:
            return replace(params, **{STOP_BORDER: value})
    return params


@dataclass(frozen=True, slots=True)
class HeldOut:
    """The pooled held-out outcomes, the borders and the checks chosen for each left-out source."""

    outcomes: list[Outcome]
    chosen: dict[str, ClassifierParams]
    checks: dict[str, tuple[ShapeCheck, ...]]


def leave_one_source_out(cases: Sequence[Case], start: ClassifierParams = DEFAULT_PARAMS, *,
                         with_checks: bool = True) -> HeldOut:
    """For each source: fit the borders, then train the shape checks, on the others; classify the
    left-out one; pool the outcomes. ``with_checks`` False: the rules alone (for comparison)."""
    sources = sorted({c.sample.source for c in cases})
    pooled: list[Outcome] = []
    chosen: dict[str, ClassifierParams] = {}
    trained: dict[str, tuple[ShapeCheck, ...]] = {}
    for source in sources:
        training = [c for c in cases if c.sample.source != source]
        params = fit_borders(training, start)
        chosen[source] = params
        trained[source] = train_checks(training, params) if with_checks else ()
        pooled.extend(classify((c for c in cases if c.sample.source == source), params, trained[source]))
    return HeldOut(pooled, chosen, trained)


def classify_held_out(cases: Sequence[Case], held: HeldOut) -> list[Outcome]:
    """Score each case with the borders and checks chosen without its source (as in ``held``):
    other views of the photos (``evaluate --distance``) held out as the photos were."""
    return [o for c in cases
            for o in classify([c], held.chosen[c.sample.source], held.checks[c.sample.source])]


def borders_of(params: ClassifierParams) -> dict[str, float]:
    """The fitted borders of ``params``, by name."""
    return {name: float(getattr(params, name)) for name in FITTED_BORDERS}
