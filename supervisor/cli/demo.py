"""``gesture-supervisor demo``: the whole daemon on a virtual CAN bus, no hardware needed.

The real control loop, core and CANopen edge run on python-can's ``virtual`` bus with two
simulated CiA 402 drives (``hil.in_process.simulated_drives``: canopen ``LocalNode`` devices from
their EDS) in the same process. Before the loop starts the supervisor configures them by SDO
exactly as real drives (identity, PDO mapping, heartbeats, dead-man, ramps; every write read
back) and prints what each drive got. Then the loop runs the built-in
scenario ``config/scenarios/demo.yaml`` (reset, point, hold, drive, open palm e-stop, reset,
fist → home). It prints each transition, the frames on the bus decoded by the DBC and the
CANopen object names (a periodic frame is printed when its content changes, at most every
half second while only its values move; counts at the end) and the robot pose from the
drives' odometry. It ends by itself with exit 0.

By default time is simulated: one clock (``FakeClock``) jumps from tick to tick and the
drives are stepped by the same clock after every tick, so the run is faster than real time
and frame for frame what it would be in real time. ``--real-time`` runs on the wall clock.

``--ros2`` also publishes on ROS 2 topics (``ros2:`` in the config, the ``[ros2]`` extra; see
:mod:`supervisor.runtime.ros2_bridge`): in real time, after waiting up to 5 s for a subscriber,
printing each gesture_commands message and each remote e-stop latch, and publishing on after the
scenario until Ctrl-C, so that a person can look with ``ros2 topic echo`` or the Fast DDS probe.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from collections import Counter, deque
from pathlib import Path
from typing import TYPE_CHECKING

from supervisor.config.loader import load_config
from supervisor.errors import ConfigError, SourceError

if TYPE_CHECKING:
    from collections.abc import Callable

    import can

    from supervisor.actuation.frame_names import FrameDescriber
    from supervisor.config.schema import SupervisorConfig
    from supervisor.runtime.control_loop import Clock, ControlLoop, TickRecord
    from supervisor.runtime.ros2_bridge import Ros2Bridge

DEFAULT_SCENARIO = Path(__file__).resolve().parents[2] / "config" / "scenarios" / "demo.yaml"
VALUE_PRINT_GAP_S = 0.5
POSE_PRINT_GAP_S = 1.0
ROS2_WAIT_S = 5.0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = sub.add_parser("demo", help="the daemon on a virtual CAN bus with two simulated drives")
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
        "--all-frames", action="store_true", help="print every frame (floods: 200+ per second)"
    )
    parser.add_argument("--verbose", action="store_true", help="also show the daemon's log lines (stderr)")
    parser.add_argument(
        "--ros2", action="store_true",
        help="publish on ROS 2 topics (ros2: in the config; needs the [ros2] extra); real time, "
        "runs on after the scenario until Ctrl-C",
    )  # fmt: skip
    parser.set_defaults(func=run)


class DemoPrinter:
    """Bus tap and loop observer that prints what happens (see the module docstring)."""

    def __init__(self, describer: FrameDescriber, clock: Clock, *, all_frames: bool = False) -> None:
        self._describer = describer
        self._clock = clock
        self._all = all_frames
        self._t0: float | None = None
        self._last: dict[str, tuple[str, str, float]] = {}  # kind -> (content, major, printed at)
        self.counts: Counter[str] = Counter()
        self._last_pose_t = float("-inf")
        self._last_command: tuple[tuple[object, object], float] = ((None, None), float("-inf"))

    def _t(self, now: float | None = None) -> float:
        now = self._clock.now() if now is None else now
        if self._t0 is None:
            self._t0 = now
        return now - self._t0

    def on_message_received(self, msg: can.Message) -> None:
        t = self._t()
        d = self._describer.describe(msg.arbitration_id, bytes(msg.data))
        direction = "RX" if msg.is_rx else "TX"
        key = f"{direction} {d.kind}"
        self.counts[key] += 1
        major = d.content.split(",")[0]
        last = self._last.get(key)
        changed = last is None or last[0] != d.content
        due = last is None or last[1] != major or t - last[2] >= VALUE_PRINT_GAP_S
        quiet = d.kind.startswith("SDO")  # the boot configuration: summarised per drive instead
        if self._all or (changed and due and not quiet):
            self._last[key] = (d.content, major, t)
            print(f"{t:7.3f}  {direction} 0x{msg.arbitration_id:03X} {d.text}")

    def on_tick(self, record: TickRecord) -> None:
        t = self._t(record.now)
        result = record.result
        moving = False
        for event in result.events:
            data = {k: v for k, v in event.as_dict().items() if k not in ("t", "kind")}
            if event.kind == "transition":
                moving = True
                print(f"{t:7.3f}  == transition {data.get('from')} -> {data.get('to')} ({data.get('cause')})")
            elif event.kind == "command":
                # homing changes its twist every tick: print a new action at once, values at most 2/s
                action = (data.get("action"), data.get("direction"))
                if action != self._last_command[0] or t - self._last_command[1] >= VALUE_PRINT_GAP_S:
                    self._last_command = (action, t)
                    print(f"{t:7.3f}  == command {' '.join(f'{k}={v}' for k, v in data.items())}")
            elif event.kind in ("reset", "fault", "fault_cleared", "latch_cleared"):
                print(f"{t:7.3f}  == {event.kind} {' '.join(f'{k}={v}' for k, v in data.items())}")
        in_motion = result.command.is_motion
        if moving or (in_motion and t - self._last_pose_t >= POSE_PRINT_GAP_S):
            self.print_pose(record)

    def print_pose(self, record: TickRecord) -> None:
        t = self._t(record.now)
        self._last_pose_t = t
        pose = record.feedback.odometry
        if pose is None:
            print(f"{t:7.3f}  pose: no odometry yet")
        else:
            print(f"{t:7.3f}  pose x={pose.x:+.3f} m y={pose.y:+.3f} m theta={pose.theta:+.3f} rad")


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

    from hil.in_process import simulated_drives  # noqa: PLC0415
    from supervisor.actuation.drive_bus import DriveBus  # noqa: PLC0415
    from supervisor.actuation.frame_names import FrameDescriber  # noqa: PLC0415
    from supervisor.actuation.supervisor_frames import load_codec  # noqa: PLC0415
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
    nodes = {cfg.can.left_node_id: "left", cfg.can.right_node_id: "right"}
    nodes[cfg.can.supervisor_node_id] = "supervisor"
    describer = FrameDescriber(codec, nodes)
    printer = DemoPrinter(describer, clock, all_frames=args.all_frames)
    print(
        f"gesture-supervisor demo: {args.scenario.name} ({scenario.duration:.1f} s) "
        f"at {cfg.control.rate_hz:.0f} Hz "
        f"on virtual CAN, drives node {cfg.can.left_node_id} (left) and {cfg.can.right_node_id} (right), "
        f"{'real time' if args.real_time or args.ros2 else 'simulated time'}"
    )
    sims = simulated_drives(cfg.can)
    drives = DriveBus(cfg.can, can.Bus(interface="virtual", channel=channel), codec, taps=[printer])
    report = drives.configure_drives((cfg.control.max_linear_mps, cfg.control.max_angular_radps))
    for done in report.configured:
        print(f"  boot: {done.describe()}; configured by SDO in {done.boot_s * 1000:.0f} ms, "
              f"{len(done.values)} objects written and read back")  # fmt: skip
        picked = ("0x6060", "0x1016", "0x6083", "0x6084", "0x6085", "0x607F")
        print("        " + ", ".join(f"{k}={v}" for k, v in done.values.items() if k.startswith(picked)))
    for refused in report.refused:
        print(f"  boot: drive_config: {refused}")
    loop = ControlLoop(cfg, source, drives, clock=clock, observers=[sims, printer],
                       stop_when_source_finished=not args.ros2)  # fmt: skip
    bridge = _start_ros2(cfg, loop) if args.ros2 else None
    if args.ros2 and bridge is None:
        loop.close()
        sims.close()
        return 1
    wall_start = time.monotonic()
    try:
        code = loop.run()
    finally:
        if bridge is not None:
            bridge.stop()
        loop.close()
        sims.close()
    wall = time.monotonic() - wall_start
    record = loop.last_record
    if record is not None:
        printer.print_pose(record)
        print(f"final state {record.result.state.value}; {loop.ticks} ticks in {wall:.2f} s wall time")
    print("frames:", ", ".join(f"{k} x{n}" for k, n in sorted(printer.counts.items())))
    return code
