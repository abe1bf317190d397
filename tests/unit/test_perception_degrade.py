"""The degrade governor: behind windows shed work in the stated order, calm windows give it back,
a level that does not fit waits longer before it is tried again, and the pose never goes below
its floor. Pure: time and counts in."""

from __future__ import annotations

from supervisor.config.perception import DegradeConfig
from supervisor.perception.degrade import SHED_ORDER, DegradeGovernor

ALL_LOOKS = ("second_look", "zoom_out", "close_up", "far")  # as a pipeline lists them
FPS = 30.0


class Camera:
    """30 frames/s in; perception publishes ``processed`` of each second's frames, evenly spread
    and always the second's last (so each call closes one window of 1 s), ``latency`` late."""

    def __init__(self, governor: DegradeGovernor) -> None:
        self.governor = governor
        self.second_index = 0
        self.frames = 1
        governor.observe(0.0, 0.03, self.frames)  # the first frame opens the first window

    def second(self, processed: int = 30, latency_s: float = 0.03, fps: int = 30) -> None:
        for i in range(1, fps + 1):
            self.frames += 1
            if (i * processed) // fps != ((i - 1) * processed) // fps:
                self.governor.observe(self.second_index + i / fps, latency_s, self.frames)
        self.second_index += 1

    def seconds(self, n: int, processed: int = 30, latency_s: float = 0.03) -> None:
        for _ in range(n):
            self.second(processed, latency_s)


def test_behind_windows_shed_in_the_stated_order_down_to_the_pose_floor() -> None:
    governor = DegradeGovernor(DegradeConfig(pose_floor_hz=8.0), ALL_LOOKS, 0.2)
    camera = Camera(governor)
    camera.seconds(2)
    assert governor.level == 0 and governor.report().shed == ()
    shed: list[tuple[str, ...]] = []
    for _ in range(12):
        camera.second(processed=20)  # a third of the frames dropped: behind
        shed.append(governor.report().shed)
    assert shed[:4] == [SHED_ORDER[:1], SHED_ORDER[:2], SHED_ORDER[:3], SHED_ORDER[:4]]
    # then the pose rate: 30 frames/s with a floor of 8 Hz allows every 2nd and 3rd frame, not 4th
    assert shed[4][-1] == "pose 1/2" and shed[5][-1] == "pose 1/3"
    assert governor.plan().pose_every == 3 and governor.max_level == 6
    report = governor.report()
    assert report.at_floor and report.behind and report.level == 6
    assert report.drop_fraction is not None and abs(report.drop_fraction - 1 / 3) < 0.05


def test_late_evidence_is_behind_even_when_no_frame_is_dropped() -> None:
    governor = DegradeGovernor(DegradeConfig(), ALL_LOOKS, envelope_latency_s=0.1)
    camera = Camera(governor)
    camera.second(latency_s=0.09)
    assert governor.level == 0
    camera.second(latency_s=0.15)
    assert governor.level == 1 and governor.plan().looks_off == {"far"}
    assert governor.report().latency_p90_ms == 150.0


def test_calm_gives_one_level_back_per_restore_wait_and_a_bounce_doubles_the_wait() -> None:
    governor = DegradeGovernor(DegradeConfig(restore_after_s=3.0), ALL_LOOKS, 0.2)
    camera = Camera(governor)
    camera.seconds(2, processed=20)
    assert governor.level == 2
    camera.seconds(3)
    assert governor.level == 2  # calm for the first windows, not yet the wait
    camera.seconds(1)
    assert governor.level == 1  # given back after 3 s calm
    camera.second(processed=20)  # behind at once: the level given back did not fit
    assert governor.level == 2
    camera.seconds(5)
    assert governor.level == 2  # now it waits 6 s
    camera.seconds(2)
    assert governor.level == 1
    camera.seconds(12)
    assert governor.level == 0  # it held: back to the base wait, all given back
    assert governor.report().changes == 6


def test_looks_the_config_switched_off_are_no_levels_and_disabled_never_sheds() -> None:
    governor = DegradeGovernor(DegradeConfig(), ("second_look",), 0.2)
    camera = Camera(governor)
    camera.seconds(1, processed=10)
    assert governor.report().shed == ("second_look",)
    off = DegradeGovernor(DegradeConfig(enabled=False), ALL_LOOKS, 0.2)
    Camera(off).seconds(5, processed=5)
    assert off.level == 0 and off.report().shed == ()
    assert off.report().behind and off.report().at_floor  # judged and said, nothing to shed


def test_a_slower_camera_leaves_fewer_pose_levels() -> None:
    governor = DegradeGovernor(DegradeConfig(pose_floor_hz=8.0), (), 0.2)
    camera = Camera(governor)
    camera.seconds(3, processed=10)
    assert governor.plan().pose_every == 3
    # the camera now delivers 10 frames/s: 10 / 8 leaves no pose level at all
    camera.seconds(1)
    for _ in range(2):
        camera.second(processed=5, fps=10)
    assert governor.max_level == 0 and governor.plan().pose_every == 1
