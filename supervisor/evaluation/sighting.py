"""What the pipeline saw in one labelled photo at one rotation (``evaluate``'s unit of work)."""

from __future__ import annotations

from dataclasses import dataclass

from supervisor.evaluation.scoring import Sample
from supervisor.gestures.face import FaceZone
from supervisor.gestures.landmarks import HandLandmarks

LOOK_ORDER = ("first", "second", "zoom_out", "close_up", "far")  # the pipeline's looks, in the order they run
LOOKS = frozenset(LOOK_ORDER)


@dataclass(frozen=True, slots=True)
class Sighting:
    """What the pipeline saw in one photo at one rotation."""

    sample: Sample
    rotation_deg: int
    hands: tuple[HandLandmarks, ...]
    looks: tuple[str, ...]  # "first" / "second" / "zoom_out" / "close_up" / "far" per hand, in that order
    faces: tuple[FaceZone, ...]
    first_look_hands: int
    second_look_ran: bool
    second_look_s: float  # time spent in the second look (0 when it did not run)
    first_look_s: float = 0.0  # time the hand landmarker took on the whole frame
    zoom_out_ran: bool = False
    zoom_out_s: float = 0.0  # time spent in the zoom-out look (0 when it did not run)
    close_up_ran: bool = False
    close_up_s: float = 0.0  # time spent in the close-up look (0 when it did not run)
    rereads: tuple[tuple[HandLandmarks, ...], ...] = ()  # per hand, the re-read look's reads (or none)

    def operator(self) -> tuple[HandLandmarks, str] | None:
        """The largest hand (the pipeline's operator rule without history) and its look."""
        index = self._operator_index()
        return None if index is None else (self.hands[index], self.looks[index])

    def operator_rereads(self) -> tuple[HandLandmarks, ...]:
        """The re-reads of :meth:`operator`'s hand (none without a hand or re-reads)."""
        index = self._operator_index()
        return () if index is None or not self.rereads else self.rereads[index]

    def _operator_index(self) -> int | None:
        if not self.hands:
            return None
        return max(range(len(self.hands)), key=lambda i: self.hands[i].area_px())

    def found_by(self, looks: frozenset[str]) -> bool:
        """Whether any of ``looks`` found a hand here (detection with only those looks)."""
        return any(look in looks for look in self.looks)
