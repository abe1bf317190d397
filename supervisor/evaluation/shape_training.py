"""Training the learned shape checks (:mod:`supervisor.gestures.shape_check`) on labelled cases.

For each checked gesture the *pool* is every upright measured hand that the rules (with the given
borders, no checks) read as that gesture or that is labelled it: the check learns exactly the
question it is asked in use, "is this candidate really a fist?". The model is an L2-regularised
logistic regression on standardised :func:`~supervisor.gestures.shape_check.shape_numbers`, its two
classes weighted equally (a pool holds ~110 fists and a handful of "O" hands), fitted by L-BFGS:
deterministic, a few milliseconds. ``C`` (the inverse regularisation) is not tuned: the held-out
figure was the same for 0.03-1 (docs/recognition.md). A pool with one class only has nothing to
learn, and that gesture gets no check.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize
from scipy.special import expit

from supervisor.evaluation.runner import Case, classify
from supervisor.gestures.classifier import DEFAULT_PARAMS, ClassifierParams
from supervisor.gestures.shape_check import CHECKED_GESTURES, ShapeCheck
from supervisor.vocabulary import Gesture

Array = npt.NDArray[np.float64]
C = 0.1


def train_checks(cases: Sequence[Case], params: ClassifierParams = DEFAULT_PARAMS) -> tuple[ShapeCheck, ...]:
    """One check per gesture of :data:`CHECKED_GESTURES` whose pool holds both classes."""
    upright = [c for c in cases if c.rotation_deg == 0 and c.features is not None]
    reads = classify(upright, params, checks=())
    checks = []
    for gesture in CHECKED_GESTURES:
        pool = [c for c, o in zip(upright, reads, strict=True)
                if gesture.value in (o.predicted, c.sample.label)]
        labels = np.array([c.sample.label == gesture.value for c in pool], dtype=float)
        if labels.size == 0 or labels.min() == labels.max():
            continue
        numbers = np.array([c.features.numbers for c in pool if c.features is not None], dtype=float)
        checks.append(fit_check(gesture, numbers, labels))
    return tuple(checks)


def fit_check(gesture: Gesture, numbers: Array, labels: Array, c: float = C) -> ShapeCheck:
    """A balanced L2 logistic regression of ``labels`` (1 = the gesture) on ``numbers``."""
    mean = numbers.mean(axis=0)
    scale = numbers.std(axis=0)
    scale[scale < 1e-9] = 1.0
    z = (numbers - mean) / scale
    positives = labels.sum()
    negatives = labels.size - positives
    weight = np.where(labels > 0, labels.size / (2 * positives), labels.size / (2 * negatives))

    def loss(theta: Array) -> tuple[float, Array]:
        w, b = theta[:-1], theta[-1]
        logit = z @ w + b
        # log(1 + e^-y*logit) with y in {-1, 1}, computed without overflow
        signed = np.where(labels > 0, logit, -logit)
        per = np.logaddexp(0.0, -signed)
        value = c * float(np.dot(weight, per)) + 0.5 * float(np.dot(w, w))
        p = expit(logit)
        residual = c * weight * (p - labels)
        grad = np.concatenate([z.T @ residual + w, [residual.sum()]])
        return value, grad

    result = minimize(loss, np.zeros(z.shape[1] + 1), jac=True, method="L-BFGS-B",
                      options={"maxiter": 5000, "gtol": 1e-10})
    theta = result.x
    return ShapeCheck(gesture, tuple(float(x) for x in mean), tuple(float(x) for x in scale),
                      tuple(float(x) for x in theta[:-1]), float(theta[-1]))
