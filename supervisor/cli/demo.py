"""``gesture-supervisor demo``: the whole daemon on a virtual CAN bus, no hardware needed.

The real control loop, core and CANopen edge run on python-can's ``virtual`` bus with the two
simulated CiA 402 drives of :mod:`~supervisor.actuation.simulated_drives` (canopen ``LocalNode``
devices from their EDS, the same drives as ``run --simulated-drives``). Before the loop starts the
supervisor configures them by SDO exactly as real drives (every write read back) and says so,
one line per drive. Then the built-in scenario ``config/scenarios/demo.yaml`` runs
(every gesture once: point, hold, drive, open palm e-stop, thumbs-up reset, peace, fist -> home).
It tells the story (:mod:`supervisor.cli.demo_story`): the gesture seen, a line per transition,
commands in m/s and rad/s beside the wheel counts sent, the drives' power state and the pose from
their odometry. ``--frames`` adds every frame on the bus decoded by the DBC and the CANopen object
names. It ends by itself with exit 0.

By default time is simulated: one clock (``FakeClock``) jumps from tick to tick and the
drives are stepped by the same clock after every tick, so the run is faster than real time
and frame for frame what it would be in real time. ``--real-time`` runs on the wall clock.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from collections import deque
from pathlib import Path
from typing import TYPE_CHECKING

from supervisor.cli._help import add_command
from supervisor.errors import ConfigError, SourceError
from supervisor.files.config_file import load_config

if TYPE_CHECKING:
    from collections.abc import Callable

    from supervisor.config.schema import SupervisorConfig
    from supervisor.recording.recorder import IncidentRecorder
    from supervisor.recording.wiring import Recording
    from supervisor.runtime.control_loop import Clock, ControlLoop, TickRecord
    from supervisor.runtime.ros2_bridge import Ros2Bridge

DEFAULT_SCENARIO = Path(__file__).resolve().parents[2] / "config" / "scenarios" / "demo.yaml"
ROS2_WAIT_S = 5.0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(
        sub, "demo", "the daemon on a virtual CAN bus with two simulated drives, told as a story",
        examples=[
            "gesture-supervisor demo                      # the built-in scenario, in simulated time",
            "gesture-supervisor demo --frames             # plus the CAN frames, decoded",
            "gesture-supervisor demo --record incidents   # MCAP recordings of its e-stop and resets",
            "gesture-supervisor demo --scenario config/scenarios/person_walks_in.yaml --real-time",
        ],
        exit_codes={0: "the scenario ran to its end", 1: "error inside the loop",
                    2: "bad config or scenario"},
    )  # fmt: skip
    parser.add_argument(
        "--config", metavar="FILE", default=None, help="configuration (default: config/default.yaml)"
    )
    parser.add_argument(
        "--scenario", metavar="FILE", type=Path, default=DEFAULT_SCENARIO, help="scenario to play"
    )
    parser.add_argument(
        "--real-time", action="store_true", help="run on the wall clock instead of simulated time"
    )
    parser.add_argument(
        "--frames", action="store_true", help="also print the CAN frames, decoded (when they change)"
    )
    parser.add_argument(
        "--all-frames", action="store_true", help="print every frame (floods: 200+ per second)"
    )
    parser.add_argument("--verbose", action="store_true", help="also show the daemon's log lines (stderr)")
    parser.add_argument(
        "--record", metavar="DIR", type=Path,
        help="run the incident recorder: an MCAP file per e-stop, fault and reset in DIR "
        "(gesture-supervisor incidents list DIR)",
    )  # fmt: skip
    parser.add_argument(
        "--ros2", action="store_true",
        help="publish on ROS 2 topics (ros2: in the config; needs the [ros2] extra); real time, "
        "runs on after the scenario until Ctrl-C",
    )  # fmt: skip
    parser.set_defaults(func=run)


class Ros2Printer:
    """Loop observer (demo --ros2): what went out on gesture_commands, how fast a remote e-stop was
    latched, the end of the scenario. Prints in the loop thread only, so lines never interleave."""

    def __init__(self, namespace: str) -> None:
        from supervisor.ros2.topics import ros_topic  # noqa: PLC0415

        self.bridge: Ros2Bridge | None = None
        self._topic: Callable[[str], str] = lambda name: ros_topic(namespace, name)
        self._published: deque[str] = deque(maxlen=100)
        self._finished = False

    def echo(self, topic: str, text: str) -> None:
        """The bridge's hook, called in its publisher thread."""
        self._published.append(f"ros2 > {self._topic(topic)} {text!r}")

    def on_tick(self, record: TickRecord) -> None:
        while self._published:
            print(self._published.popleft(), flush=True)
        latch = self.bridge.last_estop_latch if self.bridge is not None else None
        if record.inputs.remote_estop and latch is not None and latch.tick == record.index:
            print(f"ros2 < remote e-stop latched by tick {latch.tick} ({latch.ticks_in_between} tick(s) in "
                  f"between, {latch.delay_s * 1000:.1f} ms after it arrived)", flush=True)  # fmt: skip
        if record.sample.finished and not self._finished:
            self._finished = True
            print("scenario finished; still publishing on ROS 2 (Ctrl-C ends)", flush=True)


def _start_ros2(cfg: SupervisorConfig, loop: ControlLoop) -> Ros2Bridge | None:
    from supervisor.ros2.topics import PUBLISHED, ros_topic  # noqa: PLC0415
    from supervisor.runtime.ros2_bridge import Ros2Bridge  # noqa: PLC0415

    ros2 = cfg.ros2
    ns = ros2.namespace
    printer = Ros2Printer(ns)
    bridge = printer.bridge = Ros2Bridge(cfg, echo=printer.echo)
    bridge.attach(loop)
    loop.observers.append(printer)
    if not bridge.start():
        print("demo --ros2: DDS could not be started (see the error above)", file=sys.stderr)
        return None
    print(f"ros2: domain {ros2.domain_id}, interface {ros2.interface or 'default'}, topics "
          + ", ".join(f"{ros_topic(ns, t.name)} [{t.ros_type}]" for t in PUBLISHED)
          + f"; subscribed {ros_topic(ns, 'estop')} [std_msgs/msg/Bool]")  # fmt: skip
    print(f"  look: ros2 topic echo {ros_topic(ns, 'gesture_commands')} std_msgs/msg/String "
          f"(ROS_DOMAIN_ID={ros2.domain_id}), or build/fastdds-probe --domain {ros2.domain_id} "
          f"--namespace {ns}", flush=True)  # fmt: skip
    # volatile topics reach only those already matched: give a subscriber started first the chance
    print(f"  waiting up to {ROS2_WAIT_S:.0f} s for a subscriber to {ros_topic(ns, 'gesture_commands')} ...",
          flush=True)  # fmt: skip
    found = bridge.wait_for_subscriber(ROS2_WAIT_S)
    print(f"  {'subscriber matched' if found else 'no subscriber yet'}; starting the scenario", flush=True)
    return bridge


def run(args: argparse.Namespace) -> int:
    import can  # noqa: PLC0415

    from supervisor.actuation.drive_bus import DriveBus  # noqa: PLC0415
    from supervisor.actuation.frame_names import FrameDescriber  # noqa: PLC0415
    from supervisor.actuation.kinematics import BaseGeometry  # noqa: PLC0415
    from supervisor.actuation.simulated_drives import simulated_drives  # noqa: PLC0415
    from supervisor.actuation.supervisor_frames import load_codec  # noqa: PLC0415
    from supervisor.cli.demo_story import FramePrinter, StoryPrinter, Timeline, format_pose  # noqa: PLC0415
    from supervisor.cli.run import with_can_overrides  # noqa: PLC0415
    from supervisor.runtime.control_loop import ControlLoop, FakeClock, MonotonicClock  # noqa: PLC0415
    from supervisor.runtime.sources import ScenarioSource  # noqa: PLC0415

    try:
        source = ScenarioSource.from_file(args.scenario)
        scenario = source.scenario
        cfg = load_config(args.config, overrides=scenario.config, overrides_origins=scenario.config_origins)
    except SourceError as exc:
        print(exc, file=sys.stderr)
        return 2
    except ConfigError as exc:
        for line in exc.errors:
            print(line, file=sys.stderr)
        return 2
    # the demo prints every event itself; the daemon's log would say the same again on stderr
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.ERROR, format="%(levelname)s %(name)s: %(message)s"
    )
    channel = f"gesture-demo-{os.getpid()}"
    cfg = with_can_overrides(cfg, interface="virtual", channel=channel)
    if args.ros2:
        from supervisor.runtime.ros2_bridge import dds_available  # noqa: PLC0415

        if not dds_available():
            print("demo --ros2 needs the [ros2] extra: .venv/bin/pip install -c constraints.txt -e '.[ros2]'",
                  file=sys.stderr)  # fmt: skip
            return 2
        cfg = cfg.model_copy(update={"ros2": cfg.ros2.model_copy(update={"enabled": True})})
    codec = load_codec(cfg.can)
    clock: Clock = MonotonicClock() if args.real_time or args.ros2 else FakeClock()
    names = {cfg.can.left_node_id: "left", cfg.can.right_node_id: "right"}
    names[cfg.can.supervisor_node_id] = "supervisor"
    describer = FrameDescriber(codec, names)
    timeline = Timeline(clock)
    show_frames = args.frames or args.all_frames
    frames = FramePrinter(describer, timeline, all_frames=args.all_frames, show=show_frames)
    nodes = (cfg.can.left_node_id, cfg.can.right_node_id)
    story = StoryPrinter(cfg.gestures, BaseGeometry.from_config(cfg.can), nodes, timeline)
    print(
        f"gesture-supervisor demo: {args.scenario.name} ({scenario.duration:.1f} s) "
        f"at {cfg.control.rate_hz:.0f} Hz "
        f"on virtual CAN, drives node {cfg.can.left_node_id} (left) and {cfg.can.right_node_id} (right), "
        f"{'real time' if args.real_time or args.ros2 else 'simulated time'}"
    )
    sims = simulated_drives(cfg.can)
    drives = DriveBus(cfg.can, can.Bus(interface="virtual", channel=channel), codec, taps=[frames, story])
    report = drives.configure_drives((cfg.control.max_linear_mps, cfg.control.max_angular_radps))
    for done in report.configured:
        print(f"  boot: {done.describe()}; configured by SDO in {done.boot_s * 1000:.0f} ms, "
              f"{len(done.values)} objects written and read back")  # fmt: skip
        if show_frames:
            picked = ("0x6060", "0x1016", "0x6083", "0x6084", "0x6085", "0x607F")
            print("        " + ", ".join(f"{k}={v}" for k, v in done.values.items() if k.startswith(picked)))
    for refused in report.refused:
        print(f"  boot: drive_config: {refused}")
    loop = ControlLoop(cfg, source, drives, clock=sims.clock(clock), observers=[story],
                       stop_when_source_finished=not args.ros2)  # fmt: skip
    bridge = _start_ros2(cfg, loop) if args.ros2 else None
    if args.ros2 and bridge is None:
        loop.close()
        sims.close()
        return 1
    recording = _start_recording(cfg, loop, args.record)
    wall_start = time.monotonic()
    try:
        code = loop.run()
    finally:
        if bridge is not None:
            bridge.stop()
        if recording is not None:
            recording.close()
        loop.close()
        sims.close()
    wall = time.monotonic() - wall_start
    story.shutdown()
    if recording is not None and recording.recorder is not None:
        _print_recordings(recording.recorder)
    record = loop.last_record
    if record is not None:
        pose = format_pose(record.feedback.odometry)
        state = record.result.state.value
        print(f"final state {state}, {pose}; {loop.ticks} ticks in {wall:.2f} s wall time")
    total = sum(frames.counts.values())
    if show_frames:
        print("frames:", ", ".join(f"{k} x{n}" for k, n in sorted(frames.counts.items())))
    else:
        print(f"frames: {total} on the bus (--frames shows them decoded)")
    return code


def _start_recording(cfg: SupervisorConfig, loop: ControlLoop, directory: Path | None) -> Recording | None:
    if directory is None:
        return None
    from supervisor.recording.wiring import attach_recording  # noqa: PLC0415

    print(f"recorder: the last {cfg.recorder.buffer_s:g} s and the next {cfg.recorder.after_s:g} s of every "
          f"e-stop, fault and reset, as MCAP files in {directory}")  # fmt: skip
    return attach_recording(cfg, loop, directory, live=False)


def _print_recordings(recorder: IncidentRecorder) -> None:
    from supervisor.recording.store import summarize  # noqa: PLC0415

    for path in recorder.written:
        summary = summarize(path)
        print(f"recorded: {path} ({summary.incident.get('trigger')} {summary.incident.get('cause')}; "
              f"{summary.messages} messages on {len(summary.channels)} channels, {summary.duration_s:.1f} s)")
    lost = recorder.counters["dropped"] + recorder.counters["failed"]
    if lost:
        print(f"recorder: {lost} recording(s) lost (writer busy or disk refused; see the log)")
    if recorder.written:
        print(f"  look: gesture-supervisor incidents list {recorder.dir}; open a file in Foxglove")
