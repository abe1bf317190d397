"""Hands and pose on two threads: correctness, not speed (speed is ``bench``'s business).

Real MediaPipe on real video. The same frames through the sequential pipeline and the concurrent
one give identical evidence; every frame is worked on at most once by each model; evidence times
strictly increase; a pose thread that stops answering shows as stale person evidence, never as
"nobody there". The one fake: the stalled pose model of the last test (a MediaPipe call that never
returns cannot be produced on purpose), made by holding the real model's call on an event.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from perception.helpers import first_image
from supervisor.config.perception import PerceptionConfig, PoseConfig
from supervisor.config.proximity import ProximityConfig
from supervisor.core.engine import SupervisorCore
from supervisor.files.config_file import load_config
from supervisor.perception.degrade import DegradePlan
from supervisor.perception.frames import Frame, open_source
from supervisor.perception.pipeline import WAIT_FOR_OWN_POSE_S, PerceptionPipeline, PerceptionResult
from supervisor.runtime.camera_source import CameraEvidenceSource
from supervisor.vocabulary import TickInputs

pytestmark = pytest.mark.models


def _pipeline(hand: Path, pose: Path, *, concurrent: bool, max_wait_s: float = 0.01) -> PerceptionPipeline:
    cfg = PerceptionConfig(pose=PoseConfig(concurrent=concurrent, max_wait_s=max_wait_s))
    return PerceptionPipeline(cfg, ProximityConfig(), hand_model=hand, pose_model=pose)


@pytest.fixture(scope="module")
def walking_frames(data_dir: Path) -> list[Frame]:
    """The first second of a real video of a man walking (one person, in every frame)."""
    with open_source(f"video:{data_dir / 'people/assemblyai__video__walking.mp4'}") as source:
        return [frame for frame, _ in zip(source, range(30), strict=False)]


@pytest.fixture
def hand_clip(data_dir: Path, make_video: Callable[..., Path]) -> list[Frame]:
    """Real photos of an open palm, then a fist, made into a video (a person in view too)."""
    palm, fist = first_image(data_dir, "open_palm"), first_image(data_dir, "fist")
    with open_source(f"video:{make_video([(palm, 12), (fist, 12)])}") as source:
        return list(source)


def _spy_on_pose(pipe: PerceptionPipeline, gate: threading.Event | None = None, after: int = 0) -> list[int]:
    """Record the frames the real pose model is called on; with ``gate``, hold every call after
    the first ``after`` until the gate opens (the stalled model)."""
    pose = pipe._pose  # the edge the pose thread calls
    assert pose is not None
    real = pose.detect
    called: list[int] = []

    def detect(frame: Frame) -> object:
        called.append(frame.index)
        if gate is not None and len(called) > after:
            gate.wait(30.0)
        return real(frame)

    pose.detect = detect  # type: ignore[method-assign]
    return called


def test_concurrent_evidence_is_identical_to_the_sequential_path(
    hand_model_path: Path, pose_model_path: Path, walking_frames: list[Frame], hand_clip: list[Frame]
) -> None:
    frames = walking_frames + [replace(f, index=len(walking_frames) + f.index,
                                       t_capture=1.0 + f.t_capture) for f in hand_clip]

    def run(concurrent: bool) -> list[PerceptionResult]:
        with _pipeline(hand_model_path, pose_model_path, concurrent=concurrent) as pipe:
            return [pipe.process(f, pose_wait_s=WAIT_FOR_OWN_POSE_S) for f in frames]

    sequential, concurrent = run(False), run(True)
    assert [r.sample for r in concurrent] == [r.sample for r in sequential]
    for c, s in zip(concurrent, sequential, strict=True):  # numpy landmarks: compared one by one
        assert [(h.result, h.track_id, h.is_operator) for h in c.hands] == [
            (h.result, h.track_id, h.is_operator) for h in s.hands]
        assert all(np.array_equal(hc.landmarks.image, hs.landmarks.image)
                   for hc, hs in zip(c.hands, s.hands, strict=True))
    assert [r.persons_t for r in concurrent] == [f.t_capture for f in frames]
    # the comparison means something: people and hands were seen, gestures reported
    assert sum(bool(r.sample and r.sample.persons) for r in sequential) >= 25
    assert sum(bool(r.sample and r.sample.hand) for r in sequential) >= 10


def test_no_frame_twice_and_times_only_forward_when_pose_lags(
    hand_model_path: Path, pose_model_path: Path, walking_frames: list[Frame]
) -> None:
    # max_wait_s 0: never wait for the pose, so it falls behind and skips frames by design
    with _pipeline(hand_model_path, pose_model_path, concurrent=True, max_wait_s=0.0) as pipe:
        posed = _spy_on_pose(pipe)
        results = [pipe.process(f) for f in walking_frames]
        stats = pipe.pose_worker_stats()
    assert stats is not None
    assert len(posed) == len(set(posed)) and posed == sorted(posed)  # each frame at most once
    assert stats.done + stats.skipped + int(stats.busy) <= len(walking_frames)
    evidence_t = [r.sample.evidence_t for r in results if r.sample and r.sample.evidence_t is not None]
    assert len(evidence_t) == len(walking_frames)
    assert all(a < b for a, b in itertools.pairwise(evidence_t))
    persons_t = [r.persons_t for r in results]
    assert all(a <= b for a, b in itertools.pairwise(persons_t))
    assert all(p <= r.t_capture for p, r in zip(persons_t, results, strict=True))
    new = [r.pose_frame_index for r in results if r.pose_frame_index is not None]
    assert new == sorted(set(new)) and set(new) <= set(posed)  # a pose result is used once
    assert {walking_frames[i].t_capture for i in new} <= set(persons_t)


def test_a_degrade_plan_sheds_the_looks_and_gives_the_pose_every_kth_frame(
    hand_model_path: Path, pose_model_path: Path, walking_frames: list[Frame]
) -> None:
    # the walker's hands are rarely found by the first look: every optional look has work here
    def looks_run(pipe: PerceptionPipeline, frames: list[Frame]) -> set[str]:
        ran: set[str] = set()
        for frame in frames:
            ran |= set(pipe.process(frame, pose_wait_s=WAIT_FOR_OWN_POSE_S).timings_s)
        return ran & {"second_look", "zoom_out", "close_up", "far"}

    with _pipeline(hand_model_path, pose_model_path, concurrent=True) as pipe:
        assert set(pipe.optional_looks) == {"second_look", "zoom_out", "close_up", "far"}
        assert looks_run(pipe, walking_frames[:15]) >= {"second_look"}
        posed = _spy_on_pose(pipe)
        pipe.set_plan(DegradePlan(looks_off=frozenset(pipe.optional_looks), pose_every=3))
        assert looks_run(pipe, walking_frames[15:]) == set()
    assert [i - posed[0] for i in posed] == list(range(0, 15, 3))  # frames 15, 18, 21, 24, 27


def test_camera_source_publishes_each_frame_once_in_order(
    hand_model_path: Path, pose_model_path: Path, make_video: Callable[..., Path], data_dir: Path
) -> None:
    video = make_video([(first_image(data_dir, "fist"), 45)], fps=30.0)
    published: list[PerceptionResult] = []
    pipe = _pipeline(hand_model_path, pose_model_path, concurrent=True)
    source = CameraEvidenceSource(
        open_source(f"video:{video}"), pipe, 0.5, on_result=lambda r, _: published.append(r)
    ).start()
    polled = []
    try:
        for _ in range(500):
            sample = source.poll(time.monotonic())
            polled.append(sample.evidence_t)
            if sample.finished:
                break
            time.sleep(0.02)
    finally:
        source.close()
    indices = [r.frame_index for r in published]
    assert indices and indices == sorted(set(indices))
    evidence = [t for t in dict.fromkeys(polled) if t is not None]
    assert all(a < b for a, b in itertools.pairwise(evidence))
    assert all(r.persons_t <= r.t_capture for r in published)


def test_a_stalled_pose_thread_is_stale_person_evidence_not_nobody_there(
    hand_model_path: Path, pose_model_path: Path, walking_frames: list[Frame]
) -> None:
    cfg = load_config()
    core = SupervisorCore(cfg)
    stale_after = cfg.control.evidence_stale_timeout_s
    gate = threading.Event()
    try:
        with _pipeline(hand_model_path, pose_model_path, concurrent=True) as pipe:
            _spy_on_pose(pipe, gate, after=5)  # the pose model answers 5 frames, then hangs
            results = []
            for frame in walking_frames:
                wait = WAIT_FOR_OWN_POSE_S if frame.index < 5 else 0.01
                results.append(r := pipe.process(frame, pose_wait_s=wait))
                sample = r.sample
                assert sample is not None
                inputs = TickInputs(evidence_t=sample.evidence_t, hand=sample.hand,
                                    persons=sample.persons, persons_t=sample.persons_t)
                step = core.step(inputs, frame.t_capture)
                if frame.t_capture - walking_frames[4].t_capture > stale_after:
                    assert "stale_evidence" in step.causes, frame.index
            gate.set()
    finally:
        gate.set()
    last_posed = results[4]
    assert last_posed.sample is not None and last_posed.sample.persons  # the man was seen ...
    for r in results[5:]:
        assert r.sample is not None
        assert r.sample.persons == last_posed.sample.persons  # ... and is not forgotten
        assert r.sample.persons_t == walking_frames[4].t_capture  # he carries his age
    assert results[-1].t_capture - walking_frames[4].t_capture > stale_after
    assert math.isfinite(results[-1].persons_t)
