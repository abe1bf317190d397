"""The seam between whatever produces evidence (scenario file, evidence log, camera pipeline)
and the control loop.

The loop polls its source once per control tick; the source returns the newest sample it has
(or the previous one again). A source never raises into the loop for an ordinary failure: a
stalled camera or a model error becomes a :class:`~supervisor.core.types.Fault` in the sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from supervisor.core.types import Fault, HandEvidence, PersonEvidence


@dataclass(frozen=True, slots=True)
class EvidenceSample:
    """Newest perception evidence: what was seen at capture time ``evidence_t``."""

    evidence_t: float | None
    hand: HandEvidence | None = None
    persons: tuple[PersonEvidence, ...] = ()
    faults: frozenset[Fault] = frozenset()
    reset_requested: bool = False  # scenario sources can script an operator reset
    finished: bool = False  # a finite source (file, scenario) has nothing more to give


class EvidenceSource(Protocol):
    """Anything the control loop can poll for evidence. Called from the control tick."""

    def poll(self, now: float) -> EvidenceSample:
        """Return the newest sample at loop time ``now``; must not block longer than a tick."""
        ...

    def close(self) -> None:
        """Release the camera, files or models."""
        ...
