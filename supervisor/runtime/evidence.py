"""The seam between whatever produces evidence (scenario file, evidence log, camera pipeline)
and the control loop.

The loop polls its source once per control tick; the source returns the newest
:class:`~supervisor.vocabulary.EvidenceSample` it has (or the previous one again). A source never
raises into the loop for an ordinary failure: a stalled camera or a model error becomes a
:class:`~supervisor.vocabulary.Fault` in the sample.
"""

from __future__ import annotations

from typing import Protocol

from supervisor.vocabulary import EvidenceSample


class EvidenceSource(Protocol):
    """Anything the control loop can poll for evidence. Called from the control tick."""

    def poll(self, now: float) -> EvidenceSample:
        """Return the newest sample at loop time ``now``; must not block longer than a tick."""
        ...

    def close(self) -> None:
        """Release the camera, files or models."""
        ...
