"""``perception.pose.input_width_px``: the pose model sees a shrunk frame, the rest the frame's own
pixels (the camera intrinsics refer to them). Real model, real 1280x720 video."""

from __future__ import annotations

from pathlib import Path

import pytest

from supervisor.config.perception import PoseConfig
from supervisor.config.proximity import ProximityConfig
from supervisor.perception.frames import open_source
from supervisor.perception.landmarkers import PoseLandmarkerEdge, RunMode
from supervisor.proximity.camera import CameraGeometry
from supervisor.proximity.people import observe_person

pytestmark = pytest.mark.models


def test_a_shrunk_pose_input_gives_the_same_person_in_frame_pixels(
    pose_model_path: Path, data_dir: Path
) -> None:
    with open_source(f"video:{data_dir / 'people/assemblyai__video__walking.mp4'}") as source:
        frame = next(iter(source))
    assert frame.width == 1280
    cfg = ProximityConfig()
    camera = CameraGeometry.from_config(cfg.camera)
    seen = {}
    for width in (None, 640):
        with PoseLandmarkerEdge(pose_model_path, PoseConfig(input_width_px=width), RunMode.IMAGE) as edge:
            (pose,) = edge.detect(frame)
        assert pose.image_width == 1280 and pose.image_height == 720
        observed = observe_person(pose, camera, cfg)
        assert observed is not None
        seen[width] = (pose.bbox_px(), observed.estimate.distance_m)
    (box_full, d_full), (box_small, d_small) = seen[None], seen[640]
    assert box_small[2] - box_small[0] == pytest.approx(box_full[2] - box_full[0], rel=0.1)
    assert box_small[3] - box_small[1] == pytest.approx(box_full[3] - box_full[1], rel=0.1)
    assert d_small == pytest.approx(d_full, rel=0.1)  # not twice as far: pixels are the frame's
