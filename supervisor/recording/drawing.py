"""Which landmarks are joined by a line, for the annotations and the contact sheet (MediaPipe's
hand and pose topology, as its ``HAND_CONNECTIONS`` and ``POSE_CONNECTIONS`` draw them)."""

from __future__ import annotations

HAND_CONNECTIONS: tuple[tuple[int, int], ...] = (
    (0, 1), (1, 2), (2, 3), (3, 4),          # thumb
    (0, 5), (5, 6), (6, 7), (7, 8),          # index
    (5, 9), (9, 10), (10, 11), (11, 12),     # middle
    (9, 13), (13, 14), (14, 15), (15, 16),   # ring
    (13, 17), (0, 17), (17, 18), (18, 19), (19, 20),  # pinky and palm
)  # fmt: skip
POSE_CONNECTIONS: tuple[tuple[int, int], ...] = (
    (11, 12), (11, 13), (13, 15), (12, 14), (14, 16),  # shoulders, arms
    (11, 23), (12, 24), (23, 24),                      # torso
    (23, 25), (25, 27), (24, 26), (26, 28),            # legs
    (0, 11), (0, 12),                                  # head to shoulders
)  # fmt: skip
